"""`ServoStream`: motions streamed as `set_servo_cartesian` targets in mode 1 (the xArm driver's default).

A path, timed every 1/rate_hz (100 to 250 Hz) by `execution.time_path`, is checked as streamed (workspace, speeds, joints
and self-collision from the arm's joints), then sent from a thread paced by wall time; a late thread slows
the motion rather than skipping samples, so each step stays as small as planned, and two targets are never
sent less than MIN_SPACING periods apart (commands arriving within one controller cycle corrupt its
estimates: xarm_ros2 issue #89; and the controller judges speed from arrival times). `stop()` (the robot's cancel) streams a jerk-limited deceleration from the last sent
sample. An interruption ends the stream at once; a pause is answered by sending the measured pose as the
latest target, soon (PAUSE_HOLD_AFTER_S) and again once the arm rests, because a paused controller keeps the targets it
receives and goes to the latest one as soon as it is resumed (xArm-Python-SDK issue #80); another
commander is answered with a stop (state 4), since two commanders cannot both be obeyed.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.core.clock import WallClock

from ..execution import TcpTrajectory, check_trajectory, stop_path
from ..robot import Interrupted, Motion
from .gripper_worker import GripperFollower
from .sdk import Mode, State
from .units import to_sdk_poses

if TYPE_CHECKING:
    from .robot import XArmRobot

log = logging.getLogger("drivers.xarm")

# Targets closer together than planned read as faster than planned: the controller judges speed (C60, C24)
# from arrival times. At this floor a step planned at the joint speed limit (2.14 rad/s, 1.05 allowed)
# reads at most 2.8 rad/s, under the reduced joint speed set (pi rad/s), and one at the TCP limit 0.375
# m/s, under C60 at 1.2 x the reduced TCP speed (0.54 m/s).
MIN_SPACING = 0.8
PAUSE_REST_S = 1.0   # how long a paused arm is given to come to rest before its pose is sent again
# The first hold target waits this long after the last streamed one: the arm lags its targets by a step or
# two, and sent at once the way back would read as a joint speed above the limit (C24; the emulator judges
# every target from arrival times, a real controller's judgement of targets received while paused is not
# documented); a resume within it would go to the last streamed target, one step ahead.
PAUSE_HOLD_AFTER_S = 0.05


class ServoStream:
    """Mode 1: one `set_servo_cartesian` per sample of the timed path."""

    mode = Mode.SERVO

    def __init__(self, robot: XArmRobot):
        self.robot = robot
        self._last_send = -np.inf

    def prepare(self, path: TcpTrajectory, joints: np.ndarray) -> TcpTrajectory:
        """The samples to stream: `path` (timed at the servo period by `time_path`), checked as sent, from
        rest and to rest, from the arm's `joints` (TrajectoryRefused: nothing moves)."""
        robot = self.robot
        if robot._api.mode != Mode.SERVO:   # the SDK answers 0 to servo commands in another mode
            raise Interrupted(f"the xArm is in mode {robot._api.mode}, not servo mode: nothing was sent", "reconfigured")
        check_trajectory(path, robot.limits, q_start=joints)
        return path

    def run(self, motion: Motion, path: TcpTrajectory) -> None:
        """Stream `path` (in the motion thread); returns when the last sample is sent or a stop has braked."""
        robot = self.robot
        poses = to_sdk_poses(path.position, path.orientation)
        follow = GripperFollower(robot.gripper_worker, path)
        pacing = WallClock()   # holds the period; a late thread restarts its schedule rather than burst
        robot.streaming = True
        sent = -1
        try:
            for k in range(len(path.t)):
                robot.check_running()   # before a stop's brake: nothing is sent to an arm that stopped obeying
                if robot.cancelled.is_set():
                    self._brake(path, sent)
                    return
                self._send(poses[k], path.position[k], path.orientation[k])
                sent = k
                follow.update(path.t[k])
                motion.progress = float(path.t[k] / path.t[-1])
                pacing.wait(robot.dt)
        except Interrupted as exc:
            self._answer(exc.kind)
            raise
        except Exception:
            if robot.link_up() and not robot._error_code and sent >= 0:
                try:   # brake from the last sent sample rather than hold there at full speed
                    self._brake(path, sent)
                except Exception:  # noqa: BLE001 - the original failure is what the motion reports
                    log.exception("braking the xArm after a failed stream")
            raise
        finally:
            robot.streaming = False

    def _send(self, pose_sdk: np.ndarray, position: np.ndarray, orientation: np.ndarray) -> None:
        """One target, started at least MIN_SPACING servo periods after the one before returned (so it
        arrives at least that much later)."""
        gap = time.monotonic() - self._last_send
        if gap < MIN_SPACING * self.robot.dt:
            time.sleep(MIN_SPACING * self.robot.dt - gap)
        self.robot.send_servo(pose_sdk, position, orientation)
        self._last_send = time.monotonic()

    def _brake(self, path: TcpTrajectory, k: int) -> None:
        """Stream a jerk-limited deceleration from the last commanded sample `k`."""
        if k < 0:
            return
        robot = self.robot
        j = max(k - 1, 0)
        dt = max(path.t[k] - path.t[j], 1e-9)
        velocity = (path.position[k] - path.position[j]) / dt if k > j else np.zeros(3)
        rots = Rotation.from_quat(path.orientation[[j, k]])
        omega = (rots[1] * rots[0].inv()).as_rotvec() / dt if k > j else np.zeros(3)
        brake = stop_path(path.position[k], path.orientation[k], velocity, omega, robot.limits, dt=robot.dt)
        pacing = WallClock()
        for p, o, pose in zip(brake.position[1:], brake.orientation[1:], to_sdk_poses(brake.position, brake.orientation)[1:], strict=True):
            self._send(pose, p, o)
            pacing.wait(robot.dt)

    def _answer(self, kind: str) -> None:
        """What the driver does when the arm stops obeying it mid-stream (see the module docstring)."""
        robot = self.robot
        try:
            if kind == "paused":
                time.sleep(PAUSE_HOLD_AFTER_S)
                robot.hold_here()
                robot.wait_still(PAUSE_REST_S)
                robot.hold_here()
            elif kind == "foreign":
                robot.set_state(State.STOPPED)
        except Exception:  # noqa: BLE001 - the interruption is what the motion reports; the arm holds
            log.exception("answering the xArm's %s interruption", kind)

