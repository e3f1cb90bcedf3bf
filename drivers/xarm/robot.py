"""The real xArm6 with its gripper over xarm-python-sdk (the optional extra `real`).

SI units stop at this module's edge: the SDK gets millimetres and degrees. At connect the driver
sets the gripper's TCP offset and the controller's own safety boundary (`set_reduced_tcp_boundary`,
reduced TCP speed, fence mode) from the same `Limits` the trajectories are checked against, so the
controller refuses what the software checks would have refused. Every trajectory is checked before
anything moves (`drivers.execution.check_trajectory` with IK from `drivers.kinematics`) and then
follows one of two ways:

- `execution="stream"` (the default): resampled every 1/rate_hz (100 to 250 Hz) and streamed with
  `set_servo_cartesian` in mode 1 from a background thread paced by wall time; a late thread slows
  the motion rather than skipping samples, so each step stays as small as planned. `stop()` streams a
  jerk-limited deceleration (`execution.stop_path`) from the current velocity.
- `execution="waypoints"`: the thesis' post-processing (`drivers.xarm_waypoints`) into blended
  `set_position` commands in mode 0, fed while the controller's command cache holds fewer than
  `max_queued`; `stop()` pauses (state 3, the controller decelerates), then discards the queue.

State comes from the SDK's report callback; controller errors end the motion with a RobotError
message naming the code and its meaning; `recover()` runs clean_error, motion_enable(True),
set_state(0). The gripper is commanded with `wait_motion=False` so it never waits for the arm.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.errors import UserError

from .. import kinematics
from ..execution import Path, as_path, check_trajectory, plan_move, retime, stop_path
from ..robot import Limits, Motion, Robot, RobotError, RobotState, TrajectoryLike, TrajectoryRefused
from .errors import check, controller_error, describe_error, describe_warning
from .waypoints import Waypoint, quat_from_rpy_degrees, rpy_degrees, to_waypoints

log = logging.getLogger("drivers.xarm")

STREAM, WAYPOINTS = "stream", "waypoints"
SERVO_MODE, POSITION_MODE, TEACH_MODE = 1, 0, 2
MOVING, PAUSED = 1, 3
RATE_HZ = 150.0
MAX_QUEUED = 32               # set_position commands kept in the controller's cache (it holds 512)
START_TOLERANCE = (0.002, 0.02)   # m, rad: a trajectory must start this close to the TCP (one servo step)
GRIPPER_SPEED = 3000          # r/min
GRIPPER_STROKE_S = 1.5        # about the time a full stroke takes (an estimate for Motion.duration)
GRIPPER_TOLERANCE = 5.0       # vendor units
GRIPPER_STALL_S = 0.3         # no progress for this long: the fingers hold an object (done)
GRIPPER_TIMEOUT_S = 5.0
GRIPPER_FOLLOW_STEP = 20.0    # a trajectory's gripper column is re-sent when it changed this much
POLL_S = 0.005
DEFAULT_LIMITS = Limits()  # frozen, so one shared default is safe
JOIN_TIMEOUT_S = 3.0


def _sdk_factory(ip: str):
    try:
        from xarm.wrapper import XArmAPI
    except ImportError:
        raise UserError(f"cannot drive the xArm at {ip}: xarm-python-sdk is not installed "
                        "(pip install 'bt-runtime[real]')") from None
    return XArmAPI(ip, is_radian=False)


def to_sdk_poses(position: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """TCP poses (N, 3) m and (N, 4) xyzw to the SDK's (N, 6) x, y, z mm and roll, pitch, yaw degrees."""
    return np.hstack([1000.0 * np.atleast_2d(position), np.atleast_2d(rpy_degrees(orientation))])


def from_sdk_pose(pose, is_radian: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The SDK's [x, y, z, roll, pitch, yaw] (mm, degrees unless `is_radian`) to (m, xyzw)."""
    rpy = np.asarray(pose[3:6], dtype=float)
    return np.asarray(pose[:3], dtype=float) / 1000.0, quat_from_rpy_degrees(np.degrees(rpy) if is_radian else rpy)


class XArmRobot(Robot):
    """The xArm6 at `ip`. `api_factory(ip)` builds the SDK object (default: `xarm.wrapper.XArmAPI`)."""

    def __init__(self, ip: str, limits: Limits = DEFAULT_LIMITS, api_factory: Callable | None = None, *,
                 execution: str = STREAM, rate_hz: float = RATE_HZ, max_queued: int = MAX_QUEUED,
                 gripper_speed: float = GRIPPER_SPEED):
        if execution not in (STREAM, WAYPOINTS):
            raise UserError(f"xArm execution must be '{STREAM}' or '{WAYPOINTS}', not {execution!r}")
        if not 100.0 <= rate_hz <= 250.0:
            raise UserError(f"xArm streaming rate must be 100 to 250 Hz, not {rate_hz}")
        self.ip, self.limits, self.execution = ip, limits, execution
        self.dt = 1.0 / rate_hz
        self.max_queued = max_queued
        self.gripper_speed = gripper_speed
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self._cancel = threading.Event()
        self._motion: Motion | None = None
        self._thread: threading.Thread | None = None
        self._gripper_motion: Motion | None = None
        self._closed = False
        self._reports = 0
        self._sent_since_report = 0
        self._api = self._open(ip, api_factory or _sdk_factory)
        try:
            self._rad = bool(getattr(self._api, "default_is_radian", False))
            self._configure()
            self._read_initial()
            self._api.register_report_callback(self._on_report)
            if not self._error_code:
                self._enable(SERVO_MODE if execution == STREAM else POSITION_MODE)
        except BaseException:
            self._api.disconnect()
            raise

    # connection and set-up --------------------------------------------------------------------------
    @staticmethod
    def _open(ip: str, factory: Callable):
        try:
            api = factory(ip)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"cannot connect to the xArm at {ip}: {exc}") from None
        if not getattr(api, "connected", False):
            raise UserError(f"cannot connect to the xArm at {ip}: no answer (check the network cable, the IP "
                            "address and that the control box is switched on)")
        return api

    def _read_initial(self) -> None:
        code, pose = self._api.get_position(is_radian=False)
        code2, angles = self._api.get_servo_angle(is_radian=False)
        if code or code2:
            raise UserError(f"the xArm at {self.ip} answers but reports no pose (SDK codes {code}, {code2})")
        self._position, self._orientation = from_sdk_pose(pose)
        self._joints = np.radians(np.asarray(angles[:6], dtype=float))
        self._error_code, self._warn_code = int(self._api.error_code), int(self._api.warn_code)
        self._state, self._cmdnum = int(self._api.state), int(self._api.cmd_num)

    def _configure(self) -> None:
        """TCP offset, the controller's safety boundary and reduced speed from `limits`, the gripper."""
        api, lim = self._api, self.limits
        lo, hi = 1000.0 * np.asarray(lim.workspace_min), 1000.0 * np.asarray(lim.workspace_max)
        boundary = [float(v) for v in (hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])]
        steps = (
            ("set_tcp_offset", lambda: api.set_tcp_offset([0, 0, 1000.0 * kinematics.TCP_OFFSET, 0, 0, 0],
                                                          is_radian=False)),
            ("set_reduced_tcp_boundary", lambda: api.set_reduced_tcp_boundary(boundary)),
            ("set_reduced_max_tcp_speed", lambda: api.set_reduced_max_tcp_speed(1000.0 * lim.max_tcp_speed)),
            ("set_reduced_mode", lambda: api.set_reduced_mode(True)),
            ("set_fence_mode", lambda: api.set_fence_mode(True)),
            ("set_gripper_mode", lambda: api.set_gripper_mode(0)),
            ("set_gripper_enable", lambda: api.set_gripper_enable(True)),
        )
        for name, call in steps:
            self._check(call(), name)
        code, pos = api.get_gripper_position()
        self._check(code, "get_gripper_position")
        self._gripper = float(pos)

    def _enable(self, mode: int) -> None:
        if self._api.warn_code:
            self._api.clean_warn()
        self._check(self._api.motion_enable(True), "motion_enable(True)")
        self._set_mode(mode, force=True)

    def _set_mode(self, mode: int, force: bool = False) -> None:
        """Switch the controller mode; it takes effect at set_state(0)."""
        if not force and self._api.mode == mode and self._api.state not in (PAUSED, 4):
            return
        self._check(self._api.set_mode(mode), f"set_mode({mode})")
        self._check(self._api.set_state(0), "set_state(0)")
        deadline = time.monotonic() + 2.0
        while self._api.mode != mode:
            if time.monotonic() > deadline:
                raise RobotError(f"the xArm did not switch to mode {mode} (still {self._api.mode})")
            time.sleep(POLL_S)

    def _check(self, ret: int, call: str) -> None:
        check(ret, call, int(self._api.error_code), int(self._api.warn_code))

    def _on_report(self, data: dict) -> None:
        with self._lock:
            if "cartesian" in data:
                self._position, self._orientation = from_sdk_pose(data["cartesian"], self._rad)
            if "joints" in data:
                q = np.asarray(data["joints"][:6], dtype=float)
                self._joints = q if self._rad else np.radians(q)
            self._error_code = int(data.get("error_code", self._error_code))
            self._warn_code = int(data.get("warn_code", self._warn_code))
            self._state = int(data.get("state", self._state))
            self._cmdnum = int(data.get("cmdnum", self._cmdnum))
            self._sent_since_report = 0
            self._reports += 1

    # the Robot interface ----------------------------------------------------------------------------
    def state(self) -> RobotState:
        busy = self._busy()
        with self._lock:
            return RobotState(time=time.monotonic() - self._t0, joints=self._joints.copy(),
                              position=self._position.copy(), orientation=self._orientation.copy(),
                              gripper=self._gripper, moving=busy or self._state == MOVING,
                              error=describe_error(self._error_code) if self._error_code else None,
                              error_code=self._error_code)

    def execute(self, trajectory: TrajectoryLike, execution: str | None = None) -> Motion:
        """Check `trajectory` (TrajectoryRefused: nothing moves), then start it; returns at once.

        `execution` overrides the constructor's choice ("stream" or "waypoints") for this motion.
        """
        how = execution or self.execution
        if how not in (STREAM, WAYPOINTS):
            raise RobotError(f"unknown execution {how!r}: '{STREAM}' or '{WAYPOINTS}'")
        if self._busy():
            raise RobotError("the arm is moving: wait for the motion to finish or stop() it first")
        self._raise_if_fault()
        path = as_path(trajectory)
        with self._lock:
            position, orientation, joints = self._position.copy(), self._orientation.copy(), self._joints.copy()
        gap = float(np.linalg.norm(path.position[0] - position))
        turn = (Rotation.from_quat(orientation).inv() * Rotation.from_quat(path.orientation[0])).magnitude()
        if gap > START_TOLERANCE[0] or turn > START_TOLERANCE[1]:
            raise TrajectoryRefused(f"the trajectory starts {gap * 1000:.1f} mm and {np.degrees(turn):.1f} deg from "
                                    "the TCP; move_to its first pose before executing it")
        check_trajectory(path, self.limits, ik=kinematics.ik, q_start=joints)
        if how == STREAM:
            self._set_mode(SERVO_MODE)
            samples = retime(path, self.limits, dt=self.dt)
            return self._start(lambda m: self._stream(m, samples), samples.duration)
        self._set_mode(POSITION_MODE)
        waypoints = to_waypoints(path, self.limits)
        return self._start(lambda m: self._feed(m, waypoints, path), path.duration)

    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        """Jerk-limited straight line to the pose (`execution.plan_move`), checked and run like `execute`."""
        with self._lock:
            start = (self._position.copy(), self._orientation.copy())
        goal = (np.asarray(position, dtype=float), np.asarray(orientation, dtype=float))
        return self.execute(plan_move(start, goal, self.limits, speed, acc, dt=self.dt))

    def stop(self) -> None:
        """Cancel the current motion (its status becomes "stopped") and decelerate to rest in the background;
        returns at once, `state().moving` stays true until the arm rests."""
        self._cancel.set()
        if self._motion is not None:
            self._finish(self._motion, "stopped")

    def gripper(self, position: float) -> Motion:
        """Command the gripper without waiting for the arm; the Motion is done on arrival or on a grasp."""
        position = float(position)
        if not 0.0 <= position <= 850.0:
            raise TrajectoryRefused(f"gripper position {position} outside 0 (closed) .. 850 (open)")
        self._raise_if_fault()
        self._send_gripper(position)
        start = self._gripper
        motion = Motion(duration=abs(position - start) / 850.0 * GRIPPER_STROKE_S)
        if self._gripper_motion is not None and self._gripper_motion.running:
            self._gripper_motion.status = "stopped"
        self._gripper_motion = motion
        threading.Thread(target=self._watch_gripper, args=(motion, start, position), name="xarm-gripper",
                         daemon=True).start()
        return motion

    def free_drive(self, enabled: bool) -> None:
        """Joint teaching mode (mode 2: the person guides the arm) on or off; the arm must be at rest."""
        if enabled:
            if self._busy():
                raise RobotError("cannot enter free drive while the arm is moving: stop it first")
            self._set_mode(TEACH_MODE, force=True)
        else:
            self._set_mode(SERVO_MODE if self.execution == STREAM else POSITION_MODE, force=True)

    def recover(self) -> None:
        """Clear a controller error and make the arm ready: clean_error, motion_enable(True), set_state(0)."""
        self._preempt()
        api = self._api
        self._check(api.clean_error(), "clean_error")
        if api.warn_code:
            api.clean_warn()
        self._check(api.motion_enable(True), "motion_enable(True)")
        self._set_mode(SERVO_MODE if self.execution == STREAM else POSITION_MODE, force=True)
        code = int(api.error_code)
        with self._lock:
            self._error_code, self._warn_code = code, int(api.warn_code)
        if code:
            raise controller_error(code, "recovery failed")

    def close(self) -> None:
        """Stop the arm (decelerating), wait for it to rest, release the callbacks and disconnect."""
        if self._closed:
            return
        self._closed = True
        try:
            self._preempt()
        finally:
            self._api.release_report_callback(self._on_report)
            self._api.disconnect()

    # motions ----------------------------------------------------------------------------------------
    def _busy(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _finish(self, motion: Motion, status: str, error: str | None = None) -> None:
        """End `motion` once: a stopped motion stays stopped when its worker later completes or fails."""
        with self._lock:
            if motion.running:
                if status == "done":
                    motion.progress = 1.0
                motion.status, motion.error = status, error

    def _preempt(self) -> None:
        """Stop a running motion and wait until its thread has brought the arm to rest."""
        self.stop()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(JOIN_TIMEOUT_S)
            if thread.is_alive():
                raise RobotError("the previous xArm motion did not come to rest in time")

    def _start(self, worker: Callable[[Motion], None], duration: float) -> Motion:
        motion = Motion(duration=duration)
        self._cancel.clear()
        self._motion = motion
        self._thread = threading.Thread(target=self._run, args=(motion, worker), name="xarm-motion", daemon=True)
        self._thread.start()
        return motion

    def _run(self, motion: Motion, worker: Callable[[Motion], None]) -> None:
        try:
            worker(motion)
        except RobotError as exc:
            log.warning("xArm motion ended: %s", exc)
            self._finish(motion, "error", str(exc))
        except Exception as exc:  # a bug or a dropped connection must still end the motion visibly
            log.exception("xArm motion failed")
            self._finish(motion, "error", f"xArm motion failed: {exc}")

    def _raise_if_fault(self) -> None:
        with self._lock:
            error, warn = self._error_code, self._warn_code
        if error:
            raise controller_error(error, "the xArm is in error (fix the cause, then recover())")
        if warn == 11:
            raise RobotError(f"xArm warning {describe_warning(warn)}", code=warn)

    def _stream(self, motion: Motion, path: Path) -> None:
        """Servo mode: one `set_servo_cartesian` per sample, paced by wall time."""
        poses = to_sdk_poses(path.position, path.orientation)
        follow = _GripperFollower(self, path)
        deadline = time.monotonic()
        for k in range(len(path.t)):
            if self._cancel.is_set():
                self._stream_stop(path, k - 1, deadline)
                return
            self._raise_if_fault()
            self._servo(poses[k])
            follow.update(path.t[k])
            motion.progress = float(path.t[k] / path.t[-1])
            deadline = self._pace(deadline)
        self._finish(motion, "done")

    def _servo(self, pose_sdk: np.ndarray) -> None:
        ret = self._api.set_servo_cartesian([float(v) for v in pose_sdk], speed=0, mvacc=0, mvtime=0,
                                            is_radian=False)
        self._check(ret, "set_servo_cartesian")

    def _pace(self, deadline: float) -> float:
        """Sleep until the next sample is due; when late, restart the schedule rather than burst."""
        deadline += self.dt
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
            return deadline
        return time.monotonic()

    def _stream_stop(self, path: Path, k: int, deadline: float) -> None:
        """Stream a jerk-limited deceleration from the last commanded sample `k`."""
        if k < 0:
            return
        j = max(k - 1, 0)
        dt = max(path.t[k] - path.t[j], 1e-9)
        velocity = (path.position[k] - path.position[j]) / dt if k > j else np.zeros(3)
        rots = Rotation.from_quat(path.orientation[[j, k]])
        omega = (rots[1] * rots[0].inv()).as_rotvec() / dt if k > j else np.zeros(3)
        brake = stop_path(path.position[k], path.orientation[k], velocity, omega, self.limits, dt=self.dt)
        for pose in to_sdk_poses(brake.position[1:], brake.orientation[1:]):
            self._servo(pose)
            deadline = self._pace(deadline)

    def _queued(self) -> int:
        with self._lock:
            return self._cmdnum + self._sent_since_report

    def _feed(self, motion: Motion, waypoints: list[Waypoint], path: Path) -> None:
        """Position mode: blended `set_position` commands, never more than `max_queued` in the cache."""
        follow = _GripperFollower(self, path)
        total = max(len(waypoints), 1)
        sent = 0
        for wp in waypoints:
            while self._queued() >= self.max_queued and not self._cancel.is_set():
                self._raise_if_fault()
                time.sleep(POLL_S)
            if self._cancel.is_set():
                break
            self._raise_if_fault()
            self._check(self._api.set_position(**wp.set_position_kwargs()), "set_position")
            with self._lock:
                self._sent_since_report += 1
            sent += 1
            done = max(sent - self._queued(), 0)
            motion.progress = done / total
        with self._lock:
            after = self._reports
        timeout = time.monotonic() + 3.0 * path.duration + 5.0
        while not self._cancel.is_set():
            self._raise_if_fault()
            with self._lock:
                reports, cmdnum, state = self._reports, self._cmdnum, self._state
            finished = max(sent - cmdnum, 0)
            motion.progress = finished / total
            if finished:
                follow.update(waypoints[finished - 1].t)
            if reports > after + 1 and cmdnum == 0 and state != MOVING and sent == len(waypoints):
                self._finish(motion, "done")
                return
            if time.monotonic() > timeout:
                raise RobotError(f"the xArm did not finish the waypoints in {3.0 * path.duration + 5.0:.1f} s")
            time.sleep(POLL_S)
        self._pause_and_flush()

    def _pause_and_flush(self) -> None:
        """Pause (the controller decelerates along its path), wait for rest, then drop the queued moves."""
        self._check(self._api.set_state(PAUSED), "set_state(3)")
        if not self._wait_still(timeout=2.0 * self.limits.max_tcp_speed / self.limits.max_tcp_acc + 1.0):
            log.warning("the xArm was still moving when its paused queue was dropped")
        self._check(self._api.set_state(4), "set_state(4)")
        self._check(self._api.set_state(0), "set_state(0)")

    def _wait_still(self, timeout: float, still_m: float = 5e-5, reports: int = 3) -> bool:
        """Wait until `reports` consecutive reports show the TCP moving less than `still_m`."""
        deadline = time.monotonic() + timeout
        with self._lock:
            last, count, seen = self._position.copy(), self._reports, 0
        while time.monotonic() < deadline and seen < reports:
            time.sleep(POLL_S)
            with self._lock:
                if self._reports == count:
                    continue
                moved = float(np.linalg.norm(self._position - last))
                last, count = self._position.copy(), self._reports
            seen = seen + 1 if moved < still_m else 0
        return seen >= reports

    # gripper ----------------------------------------------------------------------------------------
    def _send_gripper(self, position: float) -> None:
        ret = self._api.set_gripper_position(position, wait=False, speed=self.gripper_speed, auto_enable=True,
                                             wait_motion=False)
        self._check(ret, "set_gripper_position")

    def _watch_gripper(self, motion: Motion, start_pos: float, target: float) -> None:
        """Poll the gripper until it arrives or stalls on an object (both "done") or times out."""
        start = last_change = time.monotonic()
        last = start_pos
        total = max(abs(target - start_pos), 1e-9)
        while motion.running:
            code, pos = self._api.get_gripper_position()
            now = time.monotonic()
            if code == 0 and pos is not None:
                pos = float(pos)
                with self._lock:
                    self._gripper = pos
                if abs(pos - last) >= 1.0:
                    last, last_change = pos, now
                motion.progress = float(np.clip(1.0 - abs(target - pos) / total, 0.0, 1.0))
                if abs(pos - target) <= GRIPPER_TOLERANCE or now - last_change > GRIPPER_STALL_S:
                    motion.progress, motion.status = 1.0, "done"
                    return
            if now - start > GRIPPER_TIMEOUT_S:
                motion.error, motion.status = f"the gripper did not reach {target} in {GRIPPER_TIMEOUT_S} s", "error"
                return
            time.sleep(0.05)


class _GripperFollower:
    """Sends a trajectory's gripper column (if any) as the motion passes its times, without waiting."""

    def __init__(self, robot: XArmRobot, path: Path):
        self.robot = robot
        self.times, self.values = path.t, path.gripper
        self.sent = None if path.gripper is None else float(robot._gripper)

    def update(self, t: float) -> None:
        if self.values is None:
            return
        value = float(np.clip(np.interp(t, self.times, self.values), 0.0, 850.0))
        final = t >= self.times[-1]
        if abs(value - self.sent) >= GRIPPER_FOLLOW_STEP or (final and abs(value - self.sent) >= 1.0):
            self.robot._send_gripper(value)
            self.sent = value
