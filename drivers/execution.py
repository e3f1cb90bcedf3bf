"""Checking, planning and retiming TCP trajectories before anything moves.

Trajectories are duck-typed (`drivers.robot.TrajectoryLike`): `.t (M,)`, `.position (M, 3)`,
`.orientation (M, 4 xyzw)`, optional `.gripper (M,)`. `Path` is this package's own concrete one.

- `check_trajectory` refuses (TrajectoryRefused, naming the sample and the limit) anything outside the
  workspace box, over the TCP speed/acceleration limits, outside the joint limits through IK, or near a
  singularity.
- `plan_move` is a jerk-limited point-to-point motion from ruckig: one ruckig degree of freedom is the
  path parameter s in [0, 1] of a straight line in position and a constant-axis rotation (the rotation
  vector of R_start^-1 R_goal scaled by s). Its limits are the tightest of the linear and angular ones
  divided by the path lengths, so the TCP speed, acceleration and jerk and the angular ones hold exactly.
- `retime` resamples a trajectory at a fixed step and, when it is too fast, slows it uniformly (time
  scaling keeps the path's shape, which matters for a learned pour or shake) until it fits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from . import gripper, kinematics
from .robot import Limits, TrajectoryRefused

# Finite differences of a sampled trajectory overshoot the true derivatives slightly.
TOLERANCE = 1.05
# Bounds checked before any work: a motion is planned, sampled and solved sample by sample, so one
# message asking for a move at 1e-7 m/s or spanning 1e4 s would take minutes and gigabytes.
MAX_DURATION_S = 60.0  # a skill lasts seconds; the sim solves IK for each 10 ms sample (about 1.3 s for 60 s)
MAX_SAMPLES = 60_000  # 60 s at 1 kHz
GRIPPER_MAX = gripper.OPEN  # gripper units, as Robot.gripper takes them
ANGULAR_JERK_PER_ACC = 6.0  # s^-1: angular jerk limit = max_angular_acc * this (Limits has no angular jerk)


@dataclass
class Path:
    """A time-parameterised TCP trajectory (what the drivers produce)."""

    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    gripper: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def as_path(traj) -> Path:
    """Validate a duck-typed trajectory's shapes into a Path (TrajectoryRefused naming the field)."""
    try:
        t = np.asarray(traj.t, dtype=float).reshape(-1)
        p = np.asarray(traj.position, dtype=float)
        o = np.asarray(traj.orientation, dtype=float)
    except (AttributeError, TypeError, ValueError) as exc:
        raise TrajectoryRefused(f"not a trajectory (needs t, position, orientation arrays): {exc}") from None
    g = getattr(traj, "gripper", None)
    g = None if g is None else np.asarray(g, dtype=float).reshape(-1)
    m = len(t)
    if not 2 <= m <= MAX_SAMPLES:
        raise TrajectoryRefused(f"trajectory has {m} sample(s); 2 to {MAX_SAMPLES} are accepted")
    for name, arr, shape in (("position", p, (m, 3)), ("orientation", o, (m, 4))):
        if arr.shape != shape:
            raise TrajectoryRefused(f"trajectory {name} has shape {arr.shape}, expected {shape}")
    if g is not None and g.shape != (m,):
        raise TrajectoryRefused(f"trajectory gripper has shape {g.shape}, expected ({m},)")
    for name, arr in (("t", t), ("position", p), ("orientation", o), ("gripper", g)):
        if arr is not None and not np.all(np.isfinite(arr)):
            raise TrajectoryRefused(f"trajectory {name} holds non-finite values")
    if g is not None and not np.all((g >= 0) & (g <= GRIPPER_MAX)):
        raise TrajectoryRefused(f"trajectory gripper values must lie in {gripper.RANGE}")
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if len(bad):
        raise TrajectoryRefused(f"trajectory time does not increase at sample {bad[0] + 1} (t = {t[bad[0] + 1]})")
    _check_duration(t[-1] - t[0], "trajectory")
    norms = np.linalg.norm(o, axis=1)
    if np.any(norms < 1e-6):
        raise TrajectoryRefused(f"trajectory orientation at sample {int(np.argmin(norms))} is a zero quaternion")
    return Path(t, p, o / norms[:, None], g)


def _check_duration(duration: float, what: str) -> None:
    if duration > MAX_DURATION_S:
        raise TrajectoryRefused(f"{what} would last {duration:.4g} s, more than the {MAX_DURATION_S:g} s a motion may")


def _speeds(path: Path):
    dt = np.diff(path.t)
    v = np.diff(path.position, axis=0) / dt[:, None]
    rots = Rotation.from_quat(path.orientation)
    w = (rots[1:] * rots[:-1].inv()).as_rotvec() / dt[:, None]
    tm = 0.5 * (path.t[1:] + path.t[:-1])
    a = np.diff(v, axis=0) / np.diff(tm)[:, None] if len(v) > 1 else np.zeros((0, 3))
    al = np.diff(w, axis=0) / np.diff(tm)[:, None] if len(w) > 1 else np.zeros((0, 3))
    return (np.linalg.norm(v, axis=1), np.linalg.norm(a, axis=1),
            np.linalg.norm(w, axis=1), np.linalg.norm(al, axis=1))


def check_trajectory(traj, limits: Limits, ik: Callable | None = None, q_start=None) -> np.ndarray | None:
    """Refuse `traj` (TrajectoryRefused) if any sample breaks a limit; nothing is moved either way.

    With `ik(position, quat, q_init) -> q` (e.g. `drivers.kinematics.ik`) every sample is solved from
    `q_start` (default `kinematics.HOME`) on and the joint path (M, 6) is returned after checking joint
    limits, joint speed and the singularity margin; without it the joint checks are skipped and None is
    returned.
    """
    path = as_path(traj)
    lo, hi = np.asarray(limits.workspace_min), np.asarray(limits.workspace_max)
    outside = np.nonzero(np.any((path.position < lo) | (path.position > hi), axis=1))[0]
    if len(outside):
        i = outside[0]
        raise TrajectoryRefused(
            f"sample {i} (t = {path.t[i]:.3f} s) at {np.round(path.position[i], 3).tolist()} m is outside "
            f"the workspace box {list(limits.workspace_min)} .. {list(limits.workspace_max)}")
    v, a, w, al = _speeds(path)
    for name, values, limit, unit, offset in (
            ("TCP speed", v, limits.max_tcp_speed, "m/s", 1), ("TCP acceleration", a, limits.max_tcp_acc, "m/s^2", 1),
            ("angular speed", w, limits.max_angular_speed, "rad/s", 1),
            ("angular acceleration", al, limits.max_angular_acc, "rad/s^2", 1)):
        over = np.nonzero(values > limit * TOLERANCE)[0]
        if len(over):
            i = over[0]
            raise TrajectoryRefused(f"{name} {values[i]:.3f} {unit} at sample {i + offset} "
                                    f"(t = {path.t[i + offset]:.3f} s) exceeds the limit {limit} {unit}")
    if ik is None:
        return None
    q = np.empty((len(path.t), 6))
    q_prev = kinematics.HOME if q_start is None else np.asarray(q_start, dtype=float)
    for i in range(len(path.t)):
        try:
            q[i] = ik(path.position[i], path.orientation[i], q_prev)
        except TrajectoryRefused as exc:
            raise TrajectoryRefused(f"sample {i} (t = {path.t[i]:.3f} s): {exc}") from None
        for problem in (kinematics.joint_limit_problem(q[i]),
                        kinematics.singularity_problem(q[i], limits.singularity_margin)):
            if problem:
                raise TrajectoryRefused(f"sample {i} (t = {path.t[i]:.3f} s): {problem}")
        q_prev = q[i]
    qd = np.abs(np.diff(q, axis=0)) / np.diff(path.t)[:, None]
    over = np.argwhere(qd > limits.max_joint_speed * TOLERANCE)
    if len(over):
        i, j = over[0]
        raise TrajectoryRefused(f"joint{j + 1} speed {qd[i, j]:.2f} rad/s at sample {i + 1} "
                                f"(t = {path.t[i + 1]:.3f} s) exceeds the limit {limits.max_joint_speed} rad/s")
    return q


def plan_move(start_pose, goal_pose, limits: Limits, speed: float | None = None, acc: float | None = None,
              dt: float = 0.01) -> Path:
    """Jerk-limited straight-line TCP motion between two poses `(position, quat_xyzw)`, sampled every `dt`.

    `speed` (m/s) and `acc` (m/s^2) lower the limits' linear ones; angular limits always apply.
    """
    p0, p1 = (np.asarray(p, dtype=float).reshape(3) for p in (start_pose[0], goal_pose[0]))
    R0 = Rotation.from_quat(np.asarray(start_pose[1], dtype=float).reshape(4))
    R1 = Rotation.from_quat(np.asarray(goal_pose[1], dtype=float).reshape(4))
    rotvec = (R0.inv() * R1).as_rotvec()
    length, angle = float(np.linalg.norm(p1 - p0)), float(np.linalg.norm(rotvec))
    for name, value in (("speed", speed), ("acceleration", acc)):
        if value is not None and not (np.isfinite(value) and value > 0):  # 0 is not "unset": it is refused
            raise TrajectoryRefused(f"move {name} {value} must be a positive number (or left out for the limit)")
    vmax = min(limits.max_tcp_speed, np.inf if speed is None else speed)
    amax = min(limits.max_tcp_acc, np.inf if acc is None else acc)
    jmax = limits.max_tcp_jerk * amax / limits.max_tcp_acc
    bounds = [(vmax, amax, jmax, length),
              (limits.max_angular_speed, limits.max_angular_acc,
               limits.max_angular_acc * ANGULAR_JERK_PER_ACC, angle)]
    scale = [(v / d, a / d, j / d) for v, a, j, d in bounds if d > 1e-9]
    if not scale:
        return Path(np.array([0.0, dt]), np.stack([p0, p0]), np.stack([R0.as_quat()] * 2))
    vs, as_, js = (min(x[k] for x in scale) for k in range(3))
    _check_duration(max(1.0 / vs, 2.0 * np.sqrt(1.0 / as_)), "the move")  # lower bounds of ruckig's time
    s = _ruckig_1d(vs, as_, js, dt)
    t = dt * np.arange(len(s))
    position = p0 + s[:, None] * (p1 - p0)
    orientation = (R0 * Rotation.from_rotvec(s[:, None] * rotvec)).as_quat()
    return Path(t, position, orientation)


def _ruckig_1d(vmax: float, amax: float, jmax: float, dt: float) -> np.ndarray:
    """Samples of a rest-to-rest jerk-limited motion of one coordinate from 0 to 1."""
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
    traj = Trajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise TrajectoryRefused("ruckig could not plan the move")
    times = np.append(np.arange(0.0, traj.duration, dt), traj.duration)
    if len(times) > 2 and times[-1] - times[-2] < 1e-9:
        times = times[:-1]
    return np.array([traj.at_time(float(ti))[0][0] for ti in times])


def stop_path(position, orientation, velocity, angular_velocity, limits: Limits, dt: float = 0.01) -> Path:
    """Jerk-limited deceleration to rest from a TCP state: straight on along the velocity, and about the
    angular velocity's axis, each speed brought to zero by ruckig (velocity interface) at the full linear
    and angular acceleration and jerk limits."""
    velocity, omega = np.asarray(velocity, dtype=float), np.asarray(angular_velocity, dtype=float)
    speed, spin = float(np.linalg.norm(velocity)), float(np.linalg.norm(omega))
    inp = InputParameter(2)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position = [0.0, 0.0]
    inp.current_velocity = [speed, spin]
    inp.target_velocity = [0.0, 0.0]
    inp.max_velocity = [max(limits.max_tcp_speed, speed) * 2, max(limits.max_angular_speed, spin) * 2]
    inp.max_acceleration = [limits.max_tcp_acc, limits.max_angular_acc]
    inp.max_jerk = [limits.max_tcp_jerk, limits.max_angular_acc * ANGULAR_JERK_PER_ACC]
    traj = Trajectory(2)
    if Ruckig(2).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise TrajectoryRefused("ruckig could not plan the stop")
    times = np.append(np.arange(0.0, traj.duration, dt), traj.duration + dt)
    s = np.array([traj.at_time(float(min(ti, traj.duration)))[0] for ti in times])   # (n, 2): metres, radians
    direction = velocity / speed if speed > 0 else np.zeros(3)
    axis = omega / spin if spin > 0 else np.zeros(3)
    R0 = Rotation.from_quat(orientation)
    return Path(times, np.asarray(position) + s[:, :1] * direction,
                (Rotation.from_rotvec(s[:, 1:] * axis) * R0).as_quat())


def retime(traj, limits: Limits, dt: float = 0.01) -> Path:
    """`traj` resampled every `dt` (cubic spline in position, rotation spline in orientation), slowed down
    uniformly if needed so that TCP speed and acceleration and angular ones fit `limits`."""
    path = as_path(traj)
    v, a, w, al = _speeds(path)
    factor = max(1.0, v.max(initial=0) / limits.max_tcp_speed, w.max(initial=0) / limits.max_angular_speed,
                 np.sqrt(a.max(initial=0) / limits.max_tcp_acc), np.sqrt(al.max(initial=0) / limits.max_angular_acc))
    t = (path.t - path.t[0]) * factor
    _check_duration(t[-1], "the trajectory slowed to the limits")
    new_t = np.append(np.arange(0.0, t[-1], dt), t[-1])
    if len(new_t) > 2 and new_t[-1] - new_t[-2] < 1e-9:
        new_t = new_t[:-1]
        new_t[-1] = t[-1]
    position = CubicSpline(t, path.position)(new_t)
    orientation = RotationSpline(t, Rotation.from_quat(path.orientation))(new_t).as_quat()
    gripper = None if path.gripper is None else np.interp(new_t, t, path.gripper)
    return Path(new_t, position, orientation, gripper)
