"""How the emulated controller moves the TCP: servo targets, queued linear moves, brakes.

Every control period the controller asks its current `Motion` for the next commanded TCP pose. Three
kinds exist, as on the controller:

- `ServoMotion` (mode 1): the newest `set_servo_cartesian` target, executed at once.
- `LinearMoves` (mode 0): the command cache of `set_position` moves, each a straight line with the
  orientation turned about one axis, timed by ruckig from the command's speed and acceleration; a move
  with a blending radius >= 0 hands its speed on to the next queued move instead of stopping (the
  corner is not rounded: the emulator runs through the waypoint, which is within the radius).
- `Brake`: a jerk-limited deceleration to rest from the commanded velocity (pause, stop, error), with
  the controller's own stopping limits, far above the driver's.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory
from scipy.spatial.transform import Rotation

from ...execution import stop_path
from ...robot import Limits

# The controller's own stop: decelerations well above the driver's limits (an estimate, not a vendor figure).
STOP_LIMITS = Limits(max_tcp_speed=2.0, max_tcp_acc=6.0, max_tcp_jerk=300.0, max_angular_speed=6.0,
                     max_angular_acc=30.0)
ANGULAR_SPEED = 1.0       # rad/s for the orientation part of a set_position move (the controller's own)
ANGULAR_ACC = 5.0         # rad/s^2
JERK_PER_ACC = 20.0       # s^-1: the controller's jerk limit relative to the acceleration asked for
STREAM_GAP_S = 0.05       # servo targets further apart than this are not one stream (no velocity between them)
VELOCITY_WINDOW_S = 0.02  # the commanded velocity of a servo stream: over its targets of about this long


@dataclass
class Pose:
    """A commanded TCP pose with its velocity (m, m/s, rad/s)."""

    position: np.ndarray
    rotation: Rotation
    velocity: np.ndarray
    angular_velocity: np.ndarray

    @classmethod
    def at_rest(cls, position, rotation: Rotation) -> Pose:
        return cls(np.asarray(position, float), rotation, np.zeros(3), np.zeros(3))


class Hold:
    """No motion: the commanded pose stays."""

    def step(self, pose: Pose, now: float, dt: float) -> Pose:
        return Pose.at_rest(pose.position, pose.rotation)

    @property
    def active(self) -> bool:
        return False


class ServoMotion:
    """Mode 1: the newest target received by a control period's (scheduled) time, reached in that period.
    The commanded velocity (what a brake starts from) is the targets' own over VELOCITY_WINDOW_S of their
    arrival times: per control period it would alias (150 Hz targets in 100 Hz periods read as 0.5 and 1.5
    times the speed), and between two targets whose arrivals jitter it reads up to twice the speed."""

    def __init__(self):
        self._received: deque[tuple[float, np.ndarray, Rotation]] = deque()   # (arrival, position, rotation)
        self._taken: deque[tuple[float, np.ndarray, Rotation]] = deque()      # executed, newest last
        self.last_change = -np.inf                                            # the newest arrival

    @property
    def target(self) -> tuple[np.ndarray, Rotation] | None:
        """What the arm goes to now."""
        return self._taken[-1][1:] if self._taken else None

    def set_target(self, position, rotation: Rotation, now: float) -> None:
        self._received.append((now, np.asarray(position, float), rotation))
        self.last_change = now

    def step(self, pose: Pose, now: float, dt: float) -> Pose:
        while self._received and self._received[0][0] <= now:
            self._take(self._received.popleft())
        if not self._taken:
            return Pose.at_rest(pose.position, pose.rotation)
        arrival, position, rotation = self._taken[-1]
        first = self._taken[0]
        span = arrival - first[0]
        if span <= 0 or now - arrival > max(span / max(len(self._taken) - 1, 1) * 1.5, dt):
            return Pose.at_rest(position, rotation)   # a single target, or the stream has stopped
        return Pose(position, rotation, (position - first[1]) / span, (rotation * first[2].inv()).as_rotvec() / span)

    def _take(self, received: tuple[float, np.ndarray, Rotation]) -> None:
        if self._taken and received[0] - self._taken[-1][0] > STREAM_GAP_S:
            self._taken.clear()   # not one stream: no velocity across the gap
        self._taken.append(received)
        while len(self._taken) > 2 and received[0] - self._taken[1][0] >= VELOCITY_WINDOW_S:
            self._taken.popleft()

    @property
    def active(self) -> bool:
        return bool(self._taken or self._received)


@dataclass
class LinearMove:
    """One queued `set_position` (m, m/s, m/s^2; radius in m, negative: stop at the target)."""

    position: np.ndarray
    rotation: Rotation
    speed: float
    acc: float
    radius: float


class LinearMoves:
    """Mode 0: the command cache, executed in order."""

    def __init__(self):
        self.queue: deque[LinearMove] = deque()
        self._segment: dict | None = None

    def __len__(self) -> int:
        return len(self.queue) + (self._segment is not None)

    def push(self, move: LinearMove) -> None:
        self.queue.append(move)

    def clear(self) -> None:
        self.queue.clear()
        self._segment = None

    def restart(self) -> None:
        """After a pause: the interrupted move starts again from where the arm stopped."""
        if self._segment is not None:
            self.queue.appendleft(self._segment["move"])
            self._segment = None

    @property
    def active(self) -> bool:
        return len(self) > 0

    def step(self, pose: Pose, now: float, dt: float) -> Pose:
        if self._segment is None:
            if not self.queue:
                return Pose.at_rest(pose.position, pose.rotation)
            self._segment = self._plan(pose, self.queue.popleft(), now)
        seg = self._segment
        tau = now + dt - seg["t0"]
        done = tau >= seg["trajectory"].duration
        s, ds, _ = seg["trajectory"].at_time(min(tau, seg["trajectory"].duration))
        s, ds = s[0], ds[0]
        position = seg["p0"] + s * seg["delta"]
        rotation = seg["R0"] * Rotation.from_rotvec(s * seg["rotvec"])
        result = Pose(position, rotation, ds * seg["delta"], ds * (seg["R0"].apply(seg["rotvec"])))
        if done:
            self._segment = None
        return result

    def _plan(self, pose: Pose, move: LinearMove, now: float) -> dict:
        delta = move.position - pose.position
        rotvec = (pose.rotation.inv() * move.rotation).as_rotvec()
        length, angle = float(np.linalg.norm(delta)), float(np.linalg.norm(rotvec))
        # limits of the path parameter s in [0, 1]: the tighter of the linear and the angular ones
        scale = [(move.speed / length, move.acc / length)] if length > 1e-9 else []
        if angle > 1e-9:
            scale.append((ANGULAR_SPEED / angle, ANGULAR_ACC / angle))
        vmax = min((v for v, _ in scale), default=1e3)
        amax = min((a for _, a in scale), default=1e4)
        v0 = float(np.dot(pose.velocity, delta) / length ** 2) if length > 1e-9 else 0.0
        follow = self.queue[0] if self.queue and move.radius >= 0 else None
        v1 = 0.0
        if follow is not None and length > 1e-9:
            v1 = min(vmax, follow.speed / length)
        inp = InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [1.0]
        inp.current_velocity, inp.target_velocity = [float(np.clip(v0, 0.0, vmax))], [v1]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [amax * JERK_PER_ACC]
        trajectory = Trajectory(1)
        if Ruckig(1).calculate(inp, trajectory) not in (Result.Working, Result.Finished):
            inp.target_velocity = [0.0]
            Ruckig(1).calculate(inp, trajectory)
        return {"move": move, "t0": now, "trajectory": trajectory, "p0": pose.position.copy(), "delta": delta,
                "R0": pose.rotation, "rotvec": rotvec}


class Brake:
    """Decelerate to rest from the commanded velocity with the controller's stopping limits."""

    def __init__(self, pose: Pose, now: float, dt: float):
        self.path = stop_path(pose.position, pose.rotation.as_quat(), pose.velocity, pose.angular_velocity,
                              STOP_LIMITS, dt=dt)
        self.t0 = now

    def step(self, pose: Pose, now: float, dt: float) -> Pose:
        k = int(np.clip(np.searchsorted(self.path.t, now + dt - self.t0), 0, len(self.path.t) - 1))
        position, rotation = self.path.position[k], Rotation.from_quat(self.path.orientation[k])
        return Pose(position, rotation, (position - pose.position) / dt,
                    (rotation * pose.rotation.inv()).as_rotvec() / dt)

    @property
    def active(self) -> bool:
        return True

    def finished(self, now: float) -> bool:
        return now - self.t0 >= self.path.t[-1]
