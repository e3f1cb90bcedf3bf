"""The real xArm6 with its gripper over xarm-python-sdk (the optional extra `real`).

SI units stop at this module's edge: the SDK gets millimetres and degrees. At connect the driver reads
the controller afresh (pose, joints, error, state: the SDK's properties are caches filled by reports),
refuses an arm that is moving or outside the workspace box, leaves an arm in error alone (`recover()`
arms it), and otherwise sets the gripper's TCP offset and payload, the collision sensitivity and the
controller's own safety boundary (reduced TCP boundary, reduced TCP and joint speeds, fence mode) from
the same `Limits` the trajectories are checked against, so the controller refuses what the software
checks would have refused. The reduced TCP speed is REDUCED_SPEED_MARGIN times the streamed one: the
controller's servo speed error (C60) is computed from command arrival times, which jitter.

State comes from the 100 Hz report (`report_type="real"`); it carries no error codes, so a health thread
polls them at HEALTH_HZ. Every trajectory is checked before anything moves (`drivers.execution`) and
starts from the pose the last motion commanded, confirmed by a fresh synchronous read (a stale report,
an arm that has not settled or was moved refuses the motion). Then one of two ways:

- `execution="stream"` (the default): resampled every 1/rate_hz (100 to 250 Hz) and streamed with
  `set_servo_cartesian` in mode 1 from a thread paced by wall time; a late thread slows the motion rather
  than skipping samples, so each step stays as small as planned. `stop()` streams a jerk-limited
  deceleration from the last sent sample.
- `execution="waypoints"`: the thesis' post-processing (`drivers.xarm.waypoints`) into blended
  `set_position` commands in mode 0, fed while the controller's command cache holds fewer than
  `max_queued`; `stop()` pauses (state 3, the controller decelerates), then discards the queue.

A motion that fails for any reason stops the arm (the queue is flushed, a stream brakes), and so does
the process exiting without `close()` (an atexit hook). Gripper I/O (RS-485 round trips through the
controller) runs in its own thread and, while a stream runs, only in the slot right after a servo
command, so it never delays one.
"""

from __future__ import annotations

import atexit
import logging
import threading
import time
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.clock import WallClock
from bt_runtime.errors import UserError

from .. import gripper, kinematics
from ..execution import TcpTrajectory, as_path, check_trajectory, plan_move, retime, stop_path
from ..robot import Limits, Motion, Robot, RobotError, RobotState, TrajectoryLike, TrajectoryRefused
from .errors import check, controller_error, describe_error, describe_warning, sdk_code
from .gripper_worker import GripperFollower, GripperWorker, gripper_reply
from .sdk import MOVING_STATES, Mode, State
from .waypoints import Waypoint, quat_from_rpy_degrees, rpy_degrees, to_waypoints

log = logging.getLogger("drivers.xarm")

STREAM, WAYPOINTS = "stream", "waypoints"
RATE_HZ = 150.0
MAX_QUEUED = 32               # set_position commands kept in the controller's cache (the SDK allows 512)
START_TOLERANCE = (0.002, 0.02)   # m, rad: a trajectory must start this close to the arm (one servo step)
SETTLE_S = 0.5                # a motion waits this long for the arm to settle on the last commanded pose
REPORT_MAX_AGE = 0.1          # s: a newer report than this is needed to start a motion
HEALTH_HZ = 20.0              # error/warning poll (the 100 Hz report does not carry them)
LINK_CHECK_S = 0.02           # how often the connection is checked
SDK_TIMEOUT_S = 1.0           # the SDK waits this long for a reply (its default is 2 s)
REDUCED_SPEED_MARGIN = 1.5    # controller's reduced TCP speed = this x Limits.max_tcp_speed
GRIPPER_MASS_KG = 0.82        # UFACTORY xArm Gripper (datasheet figure; check it on the real tool)
GRIPPER_COG_MM = (0.0, 0.0, 48.0)
COLLISION_SENSITIVITY = 3     # the controller's default, set explicitly
GRIPPER_SPEED = 3000          # r/min
POLL_S = 0.005
DEFAULT_LIMITS = Limits()  # frozen, so one shared default is safe
JOIN_TIMEOUT_S = 3.0


def _sdk_factory(ip: str):
    try:
        from xarm.wrapper import XArmAPI
    except ImportError:
        raise UserError(f"cannot drive the xArm at {ip}: xarm-python-sdk is not installed "
                        "(pip install 'bt-runtime[real]')") from None
    return XArmAPI(ip, is_radian=False, report_type="real")


def to_sdk_poses(position: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """TCP poses (N, 3) m and (N, 4) xyzw to the SDK's (N, 6) x, y, z mm and roll, pitch, yaw degrees."""
    return np.hstack([1000.0 * np.atleast_2d(position), np.atleast_2d(rpy_degrees(orientation))])


def from_sdk_pose(pose, is_radian: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The SDK's [x, y, z, roll, pitch, yaw] (mm, degrees unless `is_radian`) to (m, xyzw)."""
    rpy = np.asarray(pose[3:6], dtype=float)
    return np.asarray(pose[:3], dtype=float) / 1000.0, quat_from_rpy_degrees(np.degrees(rpy) if is_radian else rpy)


def _pose_gap(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
    """Distance (m) and angle (rad) between two poses (position, xyzw)."""
    turn = (Rotation.from_quat(a[1]).inv() * Rotation.from_quat(b[1])).magnitude()
    return float(np.linalg.norm(np.asarray(a[0]) - np.asarray(b[0]))), float(turn)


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
        self._closing = threading.Event()
        self._motion: Motion | None = None
        self._thread: threading.Thread | None = None
        self._commanded: tuple[np.ndarray, np.ndarray] | None = None   # where the last motion left the arm
        self._streaming = False
        self._slot = threading.Event()          # set right after each servo command: side I/O goes then
        self._closed = False
        self._reports = 0
        self._report_time = -np.inf
        self._gripper = 0.0
        self._api = self._open(ip, api_factory or _sdk_factory)
        try:
            self._api.set_timeout(SDK_TIMEOUT_S)
            self._rad = bool(getattr(self._api, "default_is_radian", False))
            self._read_initial()
            self._api.register_report_callback(self._on_report)
            if self._error_code:
                log.warning("the xArm at %s is in error %s: not arming it (fix the cause, then recover())",
                            ip, describe_error(self._error_code))
            else:
                self._arm()
        except BaseException:
            self._api.disconnect()
            raise
        self._gripper_worker = GripperWorker(self)
        for name, watch in (("xarm-health", self._poll_health), ("xarm-link", self._watch_link)):
            threading.Thread(target=watch, name=name, daemon=True).start()
        atexit.register(self.close)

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
        """Pose, joints, error and state read synchronously (the SDK's properties are not filled yet)."""
        position, orientation = self._read_pose()
        self._position, self._orientation = position, orientation
        self._joints = self._read_joints()
        self._read_health(required=True)
        code, state = self._api.get_state()
        if code:
            raise UserError(f"the xArm at {self.ip} answers but reports no state (SDK code {code})")
        self._state, self._cmdnum = int(state), 0
        if self._state in MOVING_STATES:
            raise UserError(f"the xArm at {self.ip} is moving (another program commands it): stop it first")
        lo, hi = np.asarray(self.limits.workspace_min), np.asarray(self.limits.workspace_max)
        if np.any(position < lo) or np.any(position > hi):
            raise UserError(f"the xArm's TCP at {np.round(1000 * position).tolist()} mm is outside the workspace "
                            f"box {np.round(1000 * lo).tolist()} .. {np.round(1000 * hi).tolist()} mm: move it "
                            "inside by hand (manual mode) before connecting, or the controller's fence stops it")

    def _read_pose(self) -> tuple[np.ndarray, np.ndarray]:
        code, pose = self._api.get_position(is_radian=False)
        if code:
            raise RobotError(f"the xArm reports no pose (SDK code {code})", code=code)
        return from_sdk_pose(pose)

    def _read_joints(self) -> np.ndarray:
        code, angles = self._api.get_servo_angle(is_radian=False)
        if code:
            raise RobotError(f"the xArm reports no joint angles (SDK code {code})", code=code)
        return np.radians(np.asarray(angles[:6], dtype=float))

    def _read_health(self, required: bool = False) -> None:
        """Error and warning codes afresh; when the read fails the last ones stand, unless `required`."""
        ret = self._api.get_err_warn_code()   # (0, [error, warn]), or (code, message) when disconnected
        code = sdk_code(ret)
        if code == 0:
            with self._lock:
                self._error_code, self._warn_code = (int(v) for v in ret[1][:2])
        elif required:
            raise UserError(f"the xArm at {self.ip} answers but reports no error state (SDK code {code})")

    def _arm(self) -> None:
        """Configure the controller and enable it in the execution's mode (connect and recover)."""
        if self._state == State.PAUSED:  # a paused arm blocks the SDK's set calls: drop its queue first
            self._set_state(State.STOPPED)
        self._configure()
        self._enable(Mode.SERVO if self.execution == STREAM else Mode.POSITION)
        # the payload is a queued command of the controller's: it needs the arm enabled and ready
        self._check(self._api.set_tcp_load(GRIPPER_MASS_KG, list(GRIPPER_COG_MM)), "set_tcp_load")

    def _configure(self) -> None:
        """TCP offset, collision sensitivity, the controller's safety boundary and reduced
        speeds from `limits`, the gripper."""
        api, lim = self._api, self.limits
        lo, hi = 1000.0 * np.asarray(lim.workspace_min), 1000.0 * np.asarray(lim.workspace_max)
        boundary = [float(v) for v in (hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])]
        steps = (
            ("set_tcp_offset", lambda: api.set_tcp_offset([0, 0, 1000.0 * kinematics.TCP_OFFSET, 0, 0, 0],
                                                          is_radian=False, wait=False)),
            ("set_collision_sensitivity", lambda: api.set_collision_sensitivity(COLLISION_SENSITIVITY, wait=False)),
            ("set_reduced_tcp_boundary", lambda: api.set_reduced_tcp_boundary(boundary)),
            ("set_reduced_max_tcp_speed",
             lambda: api.set_reduced_max_tcp_speed(1000.0 * lim.max_tcp_speed * REDUCED_SPEED_MARGIN)),
            ("set_reduced_max_joint_speed", lambda: api.set_reduced_max_joint_speed(lim.max_joint_speed,
                                                                                    is_radian=True)),
            ("set_reduced_mode", lambda: api.set_reduced_mode(True)),
            ("set_fence_mode", lambda: api.set_fence_mode(True)),
            ("set_gripper_mode", lambda: api.set_gripper_mode(0)),
            ("set_gripper_enable", lambda: api.set_gripper_enable(True)),
        )
        for name, call in steps:
            self._check(call(), name)
        code, states = api.get_reduced_states(is_radian=True)
        if sdk_code(code) == 0:
            log.info("xArm reduced mode %s, boundary %s mm, TCP speed %s mm/s", *states[:3])
        self._gripper = self._read_gripper()

    def _read_gripper(self) -> float:
        code, position = gripper_reply(self._api.get_gripper_position())
        self._check(code, "get_gripper_position")
        return float(position)

    def _enable(self, mode: int) -> None:
        if self._api.warn_code:
            self._api.clean_warn()
        self._check(self._api.motion_enable(True), "motion_enable(True)")
        self._set_mode(mode, force=True)

    def _set_state(self, state: State) -> None:
        self._check(self._api.set_state(state), f"set_state({int(state)})")

    def _set_mode(self, mode: Mode, force: bool = False) -> None:
        """Switch the controller mode (it takes effect at set_state(START)) and confirm it is ready."""
        if not force and self._api.mode == mode and self._state not in (State.PAUSED, State.STOPPED, State.MODE_CHANGE):
            return
        self._check(self._api.set_mode(mode), f"set_mode({int(mode)})")
        self._set_state(State.START)
        deadline = time.monotonic() + 2.0
        while self._api.mode != mode:
            if time.monotonic() > deadline:
                raise RobotError(f"the xArm did not switch to mode {mode} (still {self._api.mode})")
            time.sleep(POLL_S)
        code, state = self._api.get_state()   # the SDK masks set_state's refusals: ask the controller
        self._read_health()
        if self._error_code:
            raise controller_error(self._error_code, f"the xArm refused mode {mode}")
        if code or state not in (State.MOVING, State.READY):
            raise RobotError(f"the xArm is not ready in mode {mode} (state {state}, SDK code {code})")
        with self._lock:
            self._state = state

    def _check(self, ret, call: str) -> None:
        code = sdk_code(ret)
        if code and not self._api.connected:
            raise RobotError(f"{call}: lost the connection to the xArm at {self.ip} (SDK code {code})", code=code)
        if code:
            self._read_health()   # name the controller's error, not the SDK's "uncleared error"
        check(code, call, self._error_code, self._warn_code)

    def _on_report(self, data: dict) -> None:
        with self._lock:
            if "cartesian" in data:
                self._position, self._orientation = from_sdk_pose(data["cartesian"], self._rad)
            if "joints" in data:
                q = np.asarray(data["joints"][:6], dtype=float)
                self._joints = q if self._rad else np.radians(q)
            self._state = int(data.get("state", self._state))
            self._cmdnum = int(data.get("cmdnum", self._cmdnum))
            self._reports += 1
            self._report_time = time.monotonic()

    def _watch_link(self) -> None:
        """A lost connection ends the running motion at once (this thread never waits on the SDK's lock,
        which a command waiting for its reply holds for up to the SDK's timeout)."""
        while not self._closing.wait(LINK_CHECK_S):
            motion = self._motion
            if not self._api.connected and motion is not None and motion.running:
                log.error("lost the connection to the xArm at %s", self.ip)
                self._finish(motion, "error", f"lost the connection to the xArm at {self.ip}")

    def _poll_health(self) -> None:
        """Error and warning codes at HEALTH_HZ."""
        while not self._closing.wait(1.0 / HEALTH_HZ):
            if not self._api.connected:
                continue
            self._side_slot()
            try:
                self._read_health()
            except Exception:  # noqa: BLE001 - a dropped connection shows as connected=False next round
                log.debug("xArm health poll failed", exc_info=True)

    def _side_slot(self) -> None:
        """While a stream runs, wait for the slot right after a servo command (side I/O never delays one)."""
        if self._streaming:
            self._slot.clear()
            self._slot.wait(2 * self.dt)

    # the Robot interface ----------------------------------------------------------------------------
    def state(self) -> RobotState:
        busy = self._busy()
        with self._lock:
            return RobotState(time=time.monotonic() - self._t0, joints=self._joints.copy(),
                              position=self._position.copy(), orientation=self._orientation.copy(),
                              gripper=self._gripper, moving=busy or self._state in MOVING_STATES,
                              error=describe_error(self._error_code) if self._error_code else None,
                              error_code=self._error_code)

    def sample(self) -> RobotState:
        """A fresh measurement: pose and joints read synchronously, timed when they were read."""
        t = time.monotonic()
        position, orientation = self._read_pose()
        joints = self._read_joints()
        state = self.state()
        state.time, state.position, state.orientation, state.joints = t - self._t0, position, orientation, joints
        return state

    def execute(self, trajectory: TrajectoryLike, execution: str | None = None) -> Motion:
        """Check `trajectory` (TrajectoryRefused: nothing moves), then start it; returns at once.

        `execution` overrides the constructor's choice ("stream" or "waypoints") for this motion.
        """
        path = as_path(trajectory)
        return self._execute(path, execution, *self._start_pose())

    def _execute(self, path: TcpTrajectory, execution: str | None, start: tuple[np.ndarray, np.ndarray],
                 joints: np.ndarray) -> Motion:
        """`execute` of a path, the arm at `start` with `joints` (read by `_start_pose`)."""
        how = execution or self.execution
        if how not in (STREAM, WAYPOINTS):
            raise RobotError(f"unknown execution {how!r}: '{STREAM}' or '{WAYPOINTS}'")
        gap, turn = _pose_gap((path.position[0], path.orientation[0]), start)
        if gap > START_TOLERANCE[0] or turn > START_TOLERANCE[1]:
            raise TrajectoryRefused(f"the trajectory starts {gap * 1000:.1f} mm and {np.degrees(turn):.1f} deg from "
                                    "the TCP; move_to its first pose before executing it")
        check_trajectory(path, self.limits, q_start=joints, at_rest=False)
        if how == STREAM:
            self._set_mode(Mode.SERVO)
            if self._api.mode != Mode.SERVO:   # the SDK answers 0 to servo commands in another mode
                raise RobotError(f"the xArm is in mode {self._api.mode}, not servo mode: nothing was sent")
            samples = retime(path, self.limits, dt=self.dt)
            check_trajectory(samples, self.limits)   # what is streamed, from and to rest
            motion = self._start(lambda m: self._stream(m, samples), samples.duration)
            return self._tell(motion, path.position, path.orientation, path.t)
        self._set_mode(Mode.POSITION)
        waypoints = to_waypoints(path, self.limits)
        motion = self._start(lambda m: self._feed(m, waypoints, path), path.duration)
        return self._tell(motion, path.position, path.orientation, path.t)

    def _start_pose(self) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
        """Where a new motion starts: the pose the last motion commanded once the arm has settled on it
        (or, with none, the arm's pose), confirmed by a fresh read; and the arm's joints."""
        if self._busy():
            raise RobotError("the arm is moving: wait for the motion to finish or stop() it first")
        self._read_health()
        self._raise_if_fault()
        with self._lock:
            age = time.monotonic() - self._report_time
        if age > REPORT_MAX_AGE:
            raise RobotError(f"no state report from the xArm for {age:.2f} s (report socket down?): not moving")
        reference = self._commanded
        deadline = time.monotonic() + SETTLE_S
        while True:
            measured = self._read_pose()
            if reference is None:
                reference = measured
            gap, turn = _pose_gap(measured, reference)
            if gap <= START_TOLERANCE[0] and turn <= START_TOLERANCE[1]:
                break
            if time.monotonic() > deadline:
                raise TrajectoryRefused(f"the arm is {gap * 1000:.1f} mm and {np.degrees(turn):.1f} deg from where "
                                        f"the last motion left it after {SETTLE_S} s (still moving, or moved by "
                                        "someone): not moving")
            time.sleep(POLL_S)
        return reference, self._read_joints()

    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        """Jerk-limited straight line to the pose (`execution.plan_move`), checked and run like `execute`."""
        start, joints = self._start_pose()
        goal = (np.asarray(position, dtype=float), np.asarray(orientation, dtype=float))
        return self._execute(plan_move(start, goal, self.limits, speed, acc, dt=self.dt), None, start, joints)

    def stop(self) -> None:
        """Cancel the current motion (its status becomes "stopped") and decelerate to rest in the background;
        returns at once, `state().moving` stays true until the arm rests."""
        self._cancel.set()
        if self._motion is not None:
            self._finish(self._motion, "stopped")

    def gripper(self, position: float) -> Motion:
        """Command the gripper without waiting for the arm; the Motion is done on arrival or on a grasp."""
        position = float(position)
        if not gripper.in_range(position):
            raise TrajectoryRefused(f"gripper position {position} outside {gripper.RANGE}")
        self._raise_if_fault()
        return self._gripper_worker.command(position)

    def free_drive(self, enabled: bool) -> None:
        """Joint teaching mode (mode 2: the person guides the arm) on or off; the arm must be at rest."""
        if enabled and self._busy():
            raise RobotError("cannot enter free drive while the arm is moving: stop it first")
        self._commanded = None
        if enabled:  # through mode 0: from another mode set_mode(2) can end in mode 0 (vendor issue)
            self._set_mode(Mode.POSITION, force=True)
            self._set_mode(Mode.TEACH, force=True)
        else:
            self._set_mode(Mode.SERVO if self.execution == STREAM else Mode.POSITION, force=True)

    def recover(self) -> None:
        """Clear a controller error and make the arm ready: clean_error, then configure and enable it."""
        self._preempt()
        api = self._api
        self._check(api.clean_error(), "clean_error")
        if api.warn_code:
            api.clean_warn()
        self._read_health()
        if self._error_code:
            raise controller_error(self._error_code, "recovery failed")
        code, state = api.get_state()
        self._state = int(state) if code == 0 else self._state
        self._commanded = None
        self._arm()

    def close(self) -> None:
        """Stop the arm (decelerating), wait for it to rest, release the callbacks and disconnect."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            if self._api.connected:
                self._preempt()
        finally:
            self._closing.set()
            self._gripper_worker.close()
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
        self._commanded = None
        self._thread = threading.Thread(target=self._run, args=(motion, worker), name="xarm-motion", daemon=True)
        self._thread.start()
        return motion

    def _run(self, motion: Motion, worker: Callable[[Motion], None]) -> None:
        try:
            worker(motion)
        except Exception as exc:  # noqa: BLE001 - any failure must end the motion visibly and stop the arm
            if isinstance(exc, RobotError):
                log.warning("xArm motion ended: %s", exc)
                self._finish(motion, "error", str(exc))
            else:
                log.exception("xArm motion failed")
                self._finish(motion, "error", f"xArm motion failed: {exc}")
            self._stop_after_failure()
        finally:
            self._streaming = False

    def _stop_after_failure(self) -> None:
        """A failed motion must not leave the arm moving: the controller flushes its queue and stops."""
        if not self._api.connected:
            log.error("the xArm connection is lost: the arm's own controller holds or finishes its motion")
            return
        if self._api.mode != Mode.POSITION:
            return   # a stream has braked already (`_stream`); the controller holds the last target
        try:
            self._pause_and_flush()
        except Exception:  # noqa: BLE001 - last resort below
            log.exception("stopping the xArm after a failed motion")
            self._api.set_state(State.STOPPED)

    def _raise_if_fault(self) -> None:
        with self._lock:
            error, warn = self._error_code, self._warn_code
        if error:
            raise controller_error(error, "the xArm is in error (fix the cause, then recover())")
        if warn == 11:
            raise RobotError(f"xArm warning {describe_warning(warn)}", code=warn)

    def _stream(self, motion: Motion, path: TcpTrajectory) -> None:
        """Servo mode: one `set_servo_cartesian` per sample, paced by wall time."""
        poses = to_sdk_poses(path.position, path.orientation)
        follow = GripperFollower(self._gripper_worker, path)
        pacing = WallClock()   # holds the period; a late thread restarts its schedule rather than burst
        self._streaming = True
        sent = -1
        try:
            for k in range(len(path.t)):
                if self._cancel.is_set():
                    self._stream_stop(path, sent, pacing)
                    return
                self._raise_if_fault()
                self._servo(poses[k])
                sent = k
                self._commanded = (path.position[k], path.orientation[k])
                follow.update(path.t[k])
                motion.progress = float(path.t[k] / path.t[-1])
                pacing.wait(self.dt)
        except Exception:
            if self._api.connected and not self._error_code and sent >= 0:
                try:   # brake from the last sent sample rather than hold there at full speed
                    self._stream_stop(path, sent, WallClock())
                except Exception:  # noqa: BLE001 - the original failure is what the motion reports
                    log.exception("braking the xArm after a failed stream")
            raise
        self._finish(motion, "done")

    def _servo(self, pose_sdk: np.ndarray) -> None:
        ret = self._api.set_servo_cartesian([float(v) for v in pose_sdk], speed=0, mvacc=0, mvtime=0,
                                            is_radian=False)
        self._slot.set()
        self._check(ret, "set_servo_cartesian")

    def _stream_stop(self, path: TcpTrajectory, k: int, pacing: WallClock) -> None:
        """Stream a jerk-limited deceleration from the last commanded sample `k`."""
        if k < 0:
            return
        j = max(k - 1, 0)
        dt = max(path.t[k] - path.t[j], 1e-9)
        velocity = (path.position[k] - path.position[j]) / dt if k > j else np.zeros(3)
        rots = Rotation.from_quat(path.orientation[[j, k]])
        omega = (rots[1] * rots[0].inv()).as_rotvec() / dt if k > j else np.zeros(3)
        brake = stop_path(path.position[k], path.orientation[k], velocity, omega, self.limits, dt=self.dt)
        for p, o, pose in zip(brake.position[1:], brake.orientation[1:],
                              to_sdk_poses(brake.position[1:], brake.orientation[1:]), strict=True):
            self._servo(pose)
            self._commanded = (p, o)
            pacing.wait(self.dt)

    def _queued(self) -> int:
        """Commands in the controller's cache, asked synchronously (a report may predate the last sends)."""
        code, cmdnum = self._api.get_cmdnum()
        if code:
            raise RobotError(f"the xArm did not say how many commands it holds (SDK code {code})", code=code)
        with self._lock:
            self._cmdnum = int(cmdnum)
        return int(cmdnum)

    def _feed(self, motion: Motion, waypoints: list[Waypoint], path: TcpTrajectory) -> None:
        """Position mode: blended `set_position` commands, never more than `max_queued` in the cache."""
        follow = GripperFollower(self._gripper_worker, path)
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
            sent += 1
            motion.progress = max(sent - self._queued(), 0) / total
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
            if reports > after + 1 and cmdnum == 0 and state not in MOVING_STATES and sent == len(waypoints):
                self._commanded = (path.position[-1], path.orientation[-1])
                self._finish(motion, "done")
                return
            if time.monotonic() > timeout:
                raise RobotError(f"the xArm did not finish the waypoints in {3.0 * path.duration + 5.0:.1f} s")
            time.sleep(POLL_S)
        self._pause_and_flush()

    def _pause_and_flush(self) -> None:
        """Pause (the controller decelerates along its path), wait for rest, then drop the queued moves."""
        self._set_state(State.PAUSED)
        if not self._wait_still(timeout=2.0 * self.limits.max_tcp_speed / self.limits.max_tcp_acc + 1.0):
            log.warning("the xArm was still moving when its paused queue was dropped")
        self._set_state(State.STOPPED)
        self._set_state(State.START)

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
