"""Checking, planning and timing TCP trajectories before anything moves.

Trajectories are duck-typed (`drivers.robot.TrajectoryLike`): `.t (M,)`, `.position (M, 3)`,
`.orientation (M, 4 xyzw)`, optional `.gripper (M,)`, optional `.fit` (a `Fit`: the timing is nominal).
`TcpTrajectory` is this package's own concrete one.

- `time_path` is the one timing policy: every driver calls it before its check, and nothing else decides how fast
  a path runs. A path whose timing is exact (no `fit`) is refused when over the limits and only resampled; a
  path with nominal timing (`Fit`: a skill's, a MoveTo's) is slowed uniformly, its shape kept, until its
  speeds, accelerations and, given the arm's joints, its joint speeds fit the limits.
- `check_trajectory` refuses (TrajectoryRefused, naming the sample and the limit) anything outside the
  workspace box, over the TCP speed/acceleration limits, outside the joint limits through IK, near a
  singularity, or where the arm would touch itself or the table, or, for a trajectory that carries the
  cell as the robot knows it (`scene`), an object there (`drivers.scene_check`).
- `plan_move` is a jerk-limited point-to-point motion from ruckig: one ruckig degree of freedom is the
  path parameter s in [0, 1] of a straight line in position and a constant-axis rotation (the rotation
  vector of R_start^-1 R_goal scaled by s). Its limits are the tightest of the linear and angular ones
  divided by the path lengths, so the TCP speed, acceleration and jerk and the angular ones hold exactly.
- `retime` resamples a trajectory at a fixed step and, when it is too fast, slows it uniformly (time
  scaling keeps the path's shape, which matters for a learned pour or shake) until it fits.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from . import collision, gripper, kinematics, scene_check
from .robot import Limits, TrajectoryRefused

# Finite differences of a sampled trajectory overshoot the true derivatives slightly.
TOLERANCE = 1.05
# Bounds checked before any work: a motion is planned, sampled and solved sample by sample, so one
# message asking for a move at 1e-7 m/s or spanning 1e4 s would take minutes and gigabytes.
MAX_DURATION_S = 60.0  # a skill lasts seconds; the sim solves IK for each 10 ms sample (ik_path: ~30 ms for 60 s)
MAX_SAMPLES = 60_000  # 60 s at 1 kHz
GRIPPER_MAX = gripper.OPEN  # gripper units, as Robot.gripper takes them
ANGULAR_JERK_PER_ACC = 6.0  # s^-1: angular jerk limit = max_angular_acc * this (Limits has no angular jerk)
STRETCH, STRETCHES = 1.05, 10  # a fitted path still over the limits once resampled is slowed by STRETCH, at most STRETCHES times


@dataclass(frozen=True)
class Fit:
    """The intent of a path handed over with nominal timing (a learned skill's, a straight move's): the driver
    may slow it uniformly, its shape kept, until it fits the limits (`time_path`); `speed` (m/s) and `acc`
    (m/s^2) lower the linear ones for this motion."""

    speed: float | None = None
    acc: float | None = None

    def __post_init__(self) -> None:
        for name, value in (("speed", self.speed), ("acc", self.acc)):
            if value is not None and not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise TrajectoryRefused(f"the fit's {name} {value!r} must be a positive number (or left out for the limit)")

    def limits(self, limits: Limits) -> Limits:
        """`limits` with the linear speed and acceleration lowered to this motion's."""
        lowered = {name: min(getattr(limits, name), value) for name, value in
                   (("max_tcp_speed", self.speed), ("max_tcp_acc", self.acc)) if value is not None}
        return replace(limits, **lowered)


@dataclass
class TcpTrajectory:
    """A time-parameterised TCP trajectory: the one type the drivers produce, check, stream and receive
    over the bus (skills hand the drivers theirs as it). `scene`: the cell as the robot knew it when the
    motion was handed over, checked with the joint path (None: the arm and the table only); `as_path`,
    `retime` and `time_path` keep it. `fit`: the timing is nominal, the driver fits it to the limits
    (`Fit`); None: the timing is exact, refused when over the limits. `as_path` keeps it; what `time_path`
    returns is exact."""

    t: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    gripper: np.ndarray | None = None
    scene: scene_check.Scene | None = None
    fit: Fit | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def as_path(traj) -> TcpTrajectory:
    """Validate a duck-typed trajectory's shapes into a TcpTrajectory (TrajectoryRefused naming the field)."""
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
    return TcpTrajectory(t, p, o / norms[:, None], g, getattr(traj, "scene", None), getattr(traj, "fit", None))


def _check_duration(duration: float, what: str) -> None:
    if duration > MAX_DURATION_S:
        raise TrajectoryRefused(f"{what} would last {duration:.4g} s, more than the {MAX_DURATION_S:g} s a motion may")


def _steps_rotvec(quats: np.ndarray) -> np.ndarray:
    """Rotation vectors (M-1, 3) of q[i+1] q[i]^-1 for unit quaternions (M, 4) xyzw (scipy's Rotation
    product costs ~1.5 ms for 2000 of them; this, a tenth)."""
    v0, w0, v1, w1 = quats[:-1, :3], quats[:-1, 3:], quats[1:, :3], quats[1:, 3:]
    v = w0 * v1 - w1 * v0 - np.cross(v1, v0)
    w = (w1 * w0 + np.sum(v1 * v0, axis=1, keepdims=True))[:, 0]
    norm = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(norm, np.abs(w))   # the shorter way round
    return v * (np.sign(w + (w == 0)) * np.where(norm > 1e-12, angle / np.maximum(norm, 1e-12), 2.0))[:, None]


def _speeds(path: TcpTrajectory, at_rest: bool):
    """Norms of TCP speed (M-1,), acceleration, angular speed (M-1,) and angular acceleration: (M-2,)
    between samples, or with `at_rest` (M,), the steps from rest into the first sample and from the
    last sample to rest included (a path that starts or ends at speed would command an unbounded
    acceleration there)."""
    dt = np.diff(path.t)
    v = np.diff(path.position, axis=0) / dt[:, None]
    w = _steps_rotvec(path.orientation) / dt[:, None]
    tm = 0.5 * (path.t[1:] + path.t[:-1])
    if at_rest:
        rest = np.zeros((1, 3))
        tm = np.concatenate([[tm[0] - dt[0]], tm, [tm[-1] + dt[-1]]])
        v_ext, w_ext = np.vstack([rest, v, rest]), np.vstack([rest, w, rest])
    else:
        v_ext, w_ext = v, w
    a = np.diff(v_ext, axis=0) / np.diff(tm)[:, None] if len(v_ext) > 1 else np.zeros((0, 3))
    al = np.diff(w_ext, axis=0) / np.diff(tm)[:, None] if len(w_ext) > 1 else np.zeros((0, 3))
    return (np.linalg.norm(v, axis=1), np.linalg.norm(a, axis=1),
            np.linalg.norm(w, axis=1), np.linalg.norm(al, axis=1))


def check_trajectory(traj, limits: Limits, q_start=None, at_rest: bool = True) -> np.ndarray | None:
    """Refuse `traj` (TrajectoryRefused) if any sample breaks a limit; nothing is moved either way.

    `at_rest`: the trajectory is what the arm is commanded, from rest and to rest, so the first and last
    steps count; False for a path still to be retimed (which brings its ends to rest).

    Given the arm's joints `q_start`, every sample is solved by IK (`kinematics.ik_path`: each the
    solution nearest the one before, the first nearest `q_start`) and the joint path (M, 6) is returned
    after checking joint limits, joint speed, the singularity margin and self-collision and the table
    (`drivers.collision`), and with the trajectory's `scene` the objects in it (`drivers.scene_check`),
    with the trajectory's gripper column (without one the scene's opening, else open) on every sample;
    without it the joint checks are skipped and None is returned.
    """
    path = as_path(traj)
    lo, hi = np.asarray(limits.workspace_min), np.asarray(limits.workspace_max)
    outside = np.nonzero(np.any((path.position < lo) | (path.position > hi), axis=1))[0]
    if len(outside):
        i = outside[0]
        raise TrajectoryRefused(
            f"sample {i} (t = {path.t[i]:.3f} s) at {np.round(path.position[i], 3).tolist()} m is outside "
            f"the workspace box {list(limits.workspace_min)} .. {list(limits.workspace_max)}")
    too_fast = _over_limits(path, limits, at_rest)
    if too_fast:
        raise TrajectoryRefused(too_fast)
    if q_start is None:
        return None
    try:
        q = kinematics.ik_path(path.position, path.orientation, q_start)
    except kinematics.UnsolvedSample as exc:
        raise TrajectoryRefused(f"sample {exc.sample} (t = {path.t[exc.sample]:.3f} s): {exc}") from None
    problem = kinematics.joint_problem(q, limits.singularity_margin, limits.joint_limits)
    if problem:
        i, what = problem
        raise TrajectoryRefused(f"sample {i} (t = {path.t[i]:.3f} s): {what}")
    qd = np.abs(np.diff(q, axis=0)) / np.diff(path.t)[:, None]
    over = np.argwhere(qd > limits.max_joint_speed * TOLERANCE)
    if len(over):
        i, j = over[0]
        raise TrajectoryRefused(f"joint{j + 1} speed {qd[i, j]:.2f} rad/s at sample {i + 1} "
                                f"(t = {path.t[i + 1]:.3f} s) exceeds the limit {limits.max_joint_speed} rad/s")
    scene = path.scene
    opening = path.gripper if path.gripper is not None else \
        gripper.OPEN if scene is None or scene.gripper is None else scene.gripper
    if scene is None:
        collision.shared().check(q, opening, path.t)
    else:
        scene_check.check(q, opening, path.t, path.position, scene)
    return q


def _over_limits(path: TcpTrajectory, limits: Limits, at_rest: bool) -> str | None:
    """What breaks the TCP speed and acceleration limits (and their angular ones) by more than TOLERANCE
    (the first sample over one, named), or None."""
    v, a, w, al = _speeds(path, at_rest)
    acc_offset = 0 if at_rest else 1
    for name, values, limit, unit, offset in (
            ("TCP speed", v, limits.max_tcp_speed, "m/s", 1),
            ("TCP acceleration", a, limits.max_tcp_acc, "m/s^2", acc_offset),
            ("angular speed", w, limits.max_angular_speed, "rad/s", 1),
            ("angular acceleration", al, limits.max_angular_acc, "rad/s^2", acc_offset)):
        over = np.nonzero(values > limit * TOLERANCE)[0]
        if len(over):
            i = over[0]
            rest = " (the arm rests before and after a trajectory)" if at_rest and offset == 0 and \
                i in (0, len(path.t) - 1) else ""
            return (f"{name} {values[i]:.3f} {unit} at sample {i + offset} "
                    f"(t = {path.t[i + offset]:.3f} s) exceeds the limit {limit} {unit}{rest}")
    return None


def time_path(traj, limits: Limits, dt: float, q_start=None) -> TcpTrajectory:
    """The samples, `dt` apart, from rest and to rest, a driver runs for `traj`: the one place a path's
    timing is decided (every driver calls it before its check: `SimRobot.prepare`, `XArmRobot._execute`, and
    through them the served driver of a `RemoteRobot`; `check_trajectory` then checks the result).

    Exact timing (`traj.fit` None): checked as given (TrajectoryRefused when over the limits by more than
    TOLERANCE, not slowed) and resampled by `retime`. Nominal timing (`Fit`): a path within the limits
    (lowered to the fit's speed and acc) and at rest at its ends is only resampled; another is slowed
    uniformly, its shape kept, until its samples are within the limits themselves, not only within the
    check's tolerance: retimed at the limits over TOLERANCE, then stretched by STRETCH while still over
    (resampled, the accelerations of an uneven path, a BC rollout, can exceed the tolerance), at most
    STRETCHES times. Given the arm's joints `q_start`, it is then slowed as much as its fastest joint needs
    to keep to `max_joint_speed` (a big wrist turn at full Cartesian speed breaks it). A path that cannot
    be fitted (outside the workspace, no IK) is returned for the check to refuse."""
    path = as_path(traj)
    if path.fit is None:
        check_trajectory(path, limits, at_rest=False)
        return retime(path, limits, dt)
    lowered = path.fit.limits(limits)
    factor, ramps = _slowing(path, lowered, dt)
    if factor > 1 + 1e-9 or any(ramps):
        strict = replace(lowered, **{name: getattr(lowered, name) / TOLERANCE for name in
                                     ("max_tcp_speed", "max_tcp_acc", "max_angular_speed", "max_angular_acc")})
        timed = retime(path, strict, dt)
        for _ in range(STRETCHES):
            if _over_limits(timed, strict, at_rest=True) is None:
                break
            timed = retime(_stretched(timed, STRETCH), strict, dt)
    else:
        timed = _resampled(path, factor, ramps, dt)
    if q_start is None:
        return timed
    try:
        q = kinematics.ik_path(timed.position, timed.orientation, q_start)
    except kinematics.UnsolvedSample:
        return timed
    joint_factor = float(np.max(np.abs(np.diff(q, axis=0)) / np.diff(timed.t)[:, None])) / limits.max_joint_speed
    return timed if joint_factor <= 1.0 else retime(_stretched(timed, joint_factor), lowered, dt)


def _stretched(path: TcpTrajectory, factor: float) -> TcpTrajectory:
    """`path` slowed uniformly by `factor` (its samples kept, their times multiplied)."""
    return replace(path, t=(path.t - path.t[0]) * factor)


def plan_move(start_pose, goal_pose, limits: Limits, speed: float | None = None, acc: float | None = None,
              dt: float = 0.01) -> TcpTrajectory:
    """Jerk-limited straight-line TCP motion between two poses `(position, quat_xyzw)`, sampled every `dt`.

    `speed` (m/s) and `acc` (m/s^2) lower the limits' linear ones; angular limits always apply.
    """
    p0, p1 = (np.asarray(p, dtype=float).reshape(3) for p in (start_pose[0], goal_pose[0]))
    R0 = Rotation.from_quat(np.asarray(start_pose[1], dtype=float).reshape(4))
    R1 = Rotation.from_quat(np.asarray(goal_pose[1], dtype=float).reshape(4))
    rotvec = (R0.inv() * R1).as_rotvec()
    with np.errstate(over="ignore"):
        length, angle = float(np.linalg.norm(p1 - p0)), float(np.linalg.norm(rotvec))
    if not (np.isfinite(length) and np.isfinite(angle)):  # a target 1e308 away: no time law can be planned
        raise TrajectoryRefused(f"move target {p1.tolist()} is not a finite distance away")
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
        return TcpTrajectory(np.array([0.0, dt]), np.stack([p0, p0]), np.stack([R0.as_quat()] * 2))
    vs, as_, js = (min(x[k] for x in scale) for k in range(3))
    _check_duration(max(1.0 / vs, 2.0 * np.sqrt(1.0 / as_)), "the move")  # lower bounds of ruckig's time
    s = _ruckig_1d(vs, as_, js, dt)
    t = dt * np.arange(len(s))
    position = p0 + s[:, None] * (p1 - p0)
    orientation = (R0 * Rotation.from_rotvec(s[:, None] * rotvec)).as_quat()
    return TcpTrajectory(t, position, orientation)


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


def stop_path(position, orientation, velocity, angular_velocity, limits: Limits, dt: float = 0.01,
              ramp_s: float | None = None) -> TcpTrajectory:
    """Jerk-limited deceleration to rest from a TCP state: straight on along the velocity, and about the
    angular velocity's axis, each speed brought to zero by ruckig (velocity interface) at the full linear
    and angular acceleration and jerk limits. With `ramp_s` (an emergency stop) the jerk is whatever
    reaches each acceleration limit within `ramp_s` seconds (at least the configured jerk): from 0.1 m/s
    at 1.5 m/s^2 the arm rests in 0.08 s instead of 0.2 s, the acceleration limits kept."""
    velocity, omega = np.asarray(velocity, dtype=float), np.asarray(angular_velocity, dtype=float)
    speed, spin = float(np.linalg.norm(velocity)), float(np.linalg.norm(omega))
    inp = InputParameter(2)
    inp.control_interface = ControlInterface.Velocity
    # each speed brought to rest as fast as its own limits allow: synchronised in time (ruckig's default),
    # the linear stop waits for a wrist still turning and runs on three times as far (29 mm from 0.3 m/s
    # against 10 mm while the wrist turns at 1.7 rad/s)
    inp.synchronization = Synchronization.No
    inp.current_position = [0.0, 0.0]
    inp.current_velocity = [speed, spin]
    inp.target_velocity = [0.0, 0.0]
    inp.max_velocity = [max(limits.max_tcp_speed, speed) * 2, max(limits.max_angular_speed, spin) * 2]
    inp.max_acceleration = [limits.max_tcp_acc, limits.max_angular_acc]
    inp.max_jerk = [limits.max_tcp_jerk, limits.max_angular_acc * ANGULAR_JERK_PER_ACC]
    if ramp_s is not None:
        inp.max_jerk = [max(jerk, acc / ramp_s) for jerk, acc in zip(inp.max_jerk, inp.max_acceleration, strict=True)]
    traj = Trajectory(2)
    if Ruckig(2).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise TrajectoryRefused("ruckig could not plan the stop")
    times = np.append(np.arange(0.0, traj.duration, dt), traj.duration + dt)
    s = np.array([traj.at_time(float(min(ti, traj.duration)))[0] for ti in times])   # (n, 2): metres, radians
    direction = velocity / speed if speed > 0 else np.zeros(3)
    axis = omega / spin if spin > 0 else np.zeros(3)
    R0 = Rotation.from_quat(orientation)
    return TcpTrajectory(times, np.asarray(position) + s[:, :1] * direction,
                (Rotation.from_rotvec(s[:, 1:] * axis) * R0).as_quat())


def retime(traj, limits: Limits, dt: float = 0.01) -> TcpTrajectory:
    """`traj` resampled every `dt` (cubic spline in position, rotation spline in orientation), slowed down
    uniformly if needed so that TCP speed and acceleration and angular ones fit `limits`, and brought
    from rest and to rest along its own path where it starts or ends at speed (a learned skill's part
    ending at the gripper event does): the path is unchanged, only its timing at the ends. A trajectory
    already within them, at rest at its ends, whose samples are `dt` apart (the last at most `dt`) is
    returned as it is, from time 0."""
    path = as_path(traj)
    return _resampled(path, *_slowing(path, limits, dt), dt)


def _slowing(path: TcpTrajectory, limits: Limits, dt: float) -> tuple[float, list[float]]:
    """The uniform slowing (1: none) that brings `path`'s sampled speeds within `limits`, and the ramps
    (s, `_ramp_time`) its start and end need from and to rest at that pace."""
    v, a, w, al = _speeds(path, at_rest=False)
    factor = max(1.0, v.max(initial=0) / limits.max_tcp_speed, w.max(initial=0) / limits.max_angular_speed,
                 np.sqrt(a.max(initial=0) / limits.max_tcp_acc), np.sqrt(al.max(initial=0) / limits.max_angular_acc))
    ramps = [_ramp_time(v[i] / factor, w[i] / factor, limits, dt) for i in (0, -1)]
    while sum(ramps) > 2 * (path.t[-1] - path.t[0]) * factor:   # too short for both ramps: slow it more
        factor *= 1.25
        ramps = [_ramp_time(v[i] / factor, w[i] / factor, limits, dt) for i in (0, -1)]
    return factor, ramps


def _resampled(path: TcpTrajectory, factor: float, ramps: list[float], dt: float) -> TcpTrajectory:
    """`path` slowed by `factor`, its ends brought from and to rest over `ramps`, sampled every `dt`."""
    t = (path.t - path.t[0]) * factor
    _check_duration(t[-1] + 0.5 * sum(ramps), "the trajectory slowed to the limits")
    steps = np.diff(t)
    if factor < 1 + 1e-9 and not any(ramps) and np.all(np.abs(steps[:-1] - dt) < 1e-9) and \
            1e-9 < steps[-1] < dt + 1e-9:
        return TcpTrajectory(path.t - path.t[0], path.position, path.orientation, path.gripper, path.scene)  # the samples are it
    tau = _time_law(t[-1], *ramps, dt)
    position = CubicSpline(t, path.position)(tau)
    orientation = RotationSpline(t, Rotation.from_quat(path.orientation))(tau).as_quat()
    gripper = None if path.gripper is None else np.interp(tau, t, path.gripper)
    return TcpTrajectory(dt * np.arange(len(tau)), position, orientation, gripper, path.scene)


def _ramp_time(speed: float, spin: float, limits: Limits, dt: float) -> float:
    """How long the time law takes to bring the path's end speed from or to rest: 0 when one sample step
    does it within half the acceleration limits, else long enough that the ramp's peak acceleration
    (1.875 speed / ramp for the smoothstep) stays under half of them, the other half left to the path."""
    need = max(speed / limits.max_tcp_acc, spin / limits.max_angular_acc)
    return 0.0 if need <= 0.5 * dt else 3.75 * need


def _time_law(duration: float, ramp_in: float, ramp_out: float, dt: float) -> np.ndarray:
    """Times along the path to sample at new times 0, dt, 2dt, ...: the path's own timing in the middle; over
    `ramp_in` and `ramp_out` seconds at the ends its rate rises from 0 / falls to 0 as a quintic
    smoothstep, whose integral is ramp * (2.5x^4 - 3x^5 + x^6), x the fraction of the ramp. Hand-written:
    no library offers a time law that keeps a given path (ruckig plans its own)."""
    def integral(x):
        return 2.5 * x**4 - 3 * x**5 + x**6

    total = duration + 0.5 * (ramp_in + ramp_out)
    sigma = np.append(np.arange(0.0, total, dt), total)
    if sigma.size > 2 and sigma[-1] - sigma[-2] < 1e-9:
        sigma = sigma[:-1]
        sigma[-1] = total
    tau = sigma - 0.5 * ramp_in
    if ramp_in > 0:
        head = sigma < ramp_in
        tau[head] = ramp_in * integral(sigma[head] / ramp_in)
    if ramp_out > 0:
        tail = total - sigma < ramp_out
        tau[tail] = duration - ramp_out * integral((total - sigma[tail]) / ramp_out)
    return np.clip(tau, 0.0, duration)
