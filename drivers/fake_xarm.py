"""A fake `xarm.wrapper.XArmAPI` that holds a driver to the SDK's contract, for tests without an arm.

It models what a driver can get wrong with the real controller:

- units: millimetres and degrees unless `is_radian` (per call, or the constructor's default);
- modes 0 (position), 1 (servo), 2 (joint teaching), 4 (joint velocity), 5 (Cartesian velocity) and
  7 (Cartesian online planning); a new mode takes effect only at the next `set_state(0)`;
- states 1 moving, 2 ready and idle, 3 paused, 4 stopped; motion needs `motion_enable(True)` and
  `set_state(0)`; after a controller error the arm is stopped (state 4) and stays so until
  `clean_error()`, `motion_enable(True)`, `set_state(0)`;
- return codes like the SDK's: 0 ok, -1 not connected, -2 motion not enabled, 1 an uncleared
  error, 2 an uncleared warning, 9 state not ready to move (or the wrong mode), 12 bad parameter;
- the command cache of mode 0: `cmd_num` queued moves; at `cache_limit` the controller raises
  warning 11 and drops the command (the real SDK blocks its caller at 512 instead: a driver must
  never get there either way);
- controller errors when commands break the rules: 60 for a servo step larger than
  `servo_max_step_mm` / `servo_max_step_deg`, 35 for a TCP outside the safety boundary
  (`set_reduced_tcp_boundary` takes effect at `set_reduced_mode(True)`, enforced while
  `set_fence_mode(True)`), 40 when no joint solution exists, 24 for a velocity command over the
  controller's limits, 23 for a joint leaving its range; `inject_error(code)` raises any other;
- reports: `register_report_callback`, `register_report_location_callback` and the change callbacks
  (error/warn, state, mode, cmdnum) with the SDK's dictionaries, from a report thread;
- the gripper: `set_gripper_position(..., wait_motion=True)` (the SDK default) blocks until the arm
  stops, which a streaming driver must avoid.

Every rule a caller breaks is appended to `violations` (a test asserts it stays empty); every call
is logged in `calls`. Time advances in wall time on a report thread (`realtime=True`) or only when
a test calls `tick(dt)`. Joints follow the TCP through `drivers.kinematics` (the controller does
IK on the real arm).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from . import kinematics
from .robot import TrajectoryRefused

MODES = {0: "position", 1: "servo", 2: "joint teaching", 4: "joint velocity", 5: "Cartesian velocity",
         6: "joint online planning", 7: "Cartesian online planning"}
MOVING, READY, PAUSED, STOPPED = 1, 2, 3, 4
MAX_TCP_SPEED = 1000.0      # mm/s, the controller's limit
MAX_JOINT_SPEED = 180.0     # deg/s
ROT_MM_PER_RAD = 100.0      # path length a pure rotation counts for, mm per rad
GRIPPER_RANGE = (-10.0, 850.0)


def _pose_matrix(pose_mm_deg) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", pose_mm_deg[3:6], degrees=True).as_matrix()
    T[:3, 3] = np.asarray(pose_mm_deg[:3], dtype=float) / 1000.0
    return T


def _matrix_pose(T) -> list[float]:
    rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True)
    return [float(v) for v in (*(1000.0 * T[:3, 3]), *rpy)]


@dataclass
class _Move:
    """A queued `set_position`: a straight line with a trapezoidal speed along it (mm-equivalent path)."""

    goal: np.ndarray        # 4x4, m
    speed: float            # mm/s
    acc: float              # mm/s^2
    radius: float           # mm; > 0 blends into the next move without stopping
    start: np.ndarray | None = None
    length: float = 0.0
    s: float = 0.0


class FakeXArmAPI:
    """Stand-in for `XArmAPI(port, is_radian=False, do_not_open=False)`; see the module docstring."""

    def __init__(self, port=None, is_radian=False, do_not_open=False, *, realtime=True, report_hz=100.0,
                 cache_limit=512, servo_max_step_mm=5.0, servo_max_step_deg=3.0, reachable=True,
                 q0=kinematics.HOME, grasp_at: float | None = None):
        self.port = port
        self._default_is_radian = bool(is_radian)
        self.realtime = realtime
        self.report_period = 1.0 / report_hz
        self.cache_limit = cache_limit
        self.servo_max_step_mm = servo_max_step_mm
        self.servo_max_step_deg = servo_max_step_deg
        self.reachable = reachable
        self.grasp_at = grasp_at      # the gripper stalls here when closing (an object between the fingers)
        self.calls: list[tuple[str, dict]] = []
        self.violations: list[str] = []
        self._lock = threading.RLock()
        self._callbacks: dict[str, list] = {k: [] for k in ("report", "location", "error_warn", "state",
                                                             "mode", "cmdnum")}
        self._connected = False
        self._thread: threading.Thread | None = None
        self._t = 0.0
        self._q = np.asarray(q0, dtype=float).copy()
        self._tcp_offset = np.eye(4)
        self._T = self._fk(self._q)
        self._mode = 0
        self._pending_mode: int | None = None
        self._state = STOPPED
        self._enabled = False
        self._error = 0
        self._warn = 0
        self._queue: deque[_Move] = deque()
        self._v = 0.0                        # speed along the current move, mm/s
        self._servo_until = -1.0             # servo commands keep the state "moving" until then
        self._velocity = np.zeros(6)         # mode 4 (rad/s) or 5 (m/s, rad/s) command
        self._velocity_until = np.inf
        self._last_position = _matrix_pose(self._T)
        self._last_speed, self._last_acc = 100.0, 2000.0
        self._boundary_pending: list[float] | None = None
        self._boundary: list[float] | None = None
        self._fence = False
        self._reduced = False
        self._reduced_speed = 250.0
        self._gripper_enabled = False
        self._gripper = 850.0
        self._gripper_target = 850.0
        self._gripper_speed = 5000.0         # r/min; 5000 sweeps the whole stroke in about a second
        self._last_report: dict = {}
        if not do_not_open:
            self.connect()

    # connection ---------------------------------------------------------------------------------------
    def connect(self, port=None, **kwargs):
        self._log("connect", port=port)
        if not self.reachable:
            raise Exception(f"connect {port or self.port} failed: connect socket failed")   # as the SDK does
        self._connected = True
        if self.realtime and self._thread is None:
            self._thread = threading.Thread(target=self._run, name="fake-xarm-report", daemon=True)
            self._thread.start()

    def disconnect(self):
        self._log("disconnect")
        self._connected = False
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None

    @property
    def connected(self) -> bool:
        return self._connected

    # properties the SDK updates from reports ------------------------------------------------------------
    @property
    def default_is_radian(self) -> bool:
        return self._default_is_radian

    @property
    def error_code(self) -> int:
        return self._error

    @property
    def warn_code(self) -> int:
        return self._warn

    @property
    def has_error(self) -> bool:
        return self._error != 0

    @property
    def has_warn(self) -> bool:
        return self._warn != 0

    @property
    def has_err_warn(self) -> bool:
        return self.has_error or self.has_warn

    @property
    def cmd_num(self) -> int:
        return len(self._queue)

    @property
    def mode(self) -> int:
        return self._mode

    @property
    def state(self) -> int:
        return self._state

    @property
    def position(self) -> list[float]:
        return self._out_pose(self._T, None)

    @property
    def angles(self) -> list[float]:
        return self._out_joints(None)

    @property
    def last_used_position(self) -> list[float]:
        return self._out_pose(_pose_matrix(self._last_position), None)

    @property
    def realtime_tcp_speed(self) -> float:
        return self._v

    @property
    def version(self) -> str:
        return "fake-1.0.0"

    # state and mode ---------------------------------------------------------------------------------
    def motion_enable(self, enable=True, servo_id=None):
        self._log("motion_enable", enable=enable, servo_id=servo_id)
        with self._lock:
            if not self._connected:
                return -1
            if enable and self._error:
                return self._refuse("motion_enable(True) with an uncleared error", 1)
            self._enabled = bool(enable)
            self._halt()
            self._state = STOPPED
            return 0

    def set_mode(self, mode=0):
        self._log("set_mode", mode=mode)
        with self._lock:
            if not self._connected:
                return -1
            if mode not in MODES:
                return self._refuse(f"set_mode({mode}): no such mode", 12)
            self._pending_mode = mode
            return 0

    def set_state(self, state=0):
        self._log("set_state", state=state)
        with self._lock:
            if not self._connected:
                return -1
            if state == 0:
                if self._error:
                    return self._refuse("set_state(0) with an uncleared error", 1)
                if not self._enabled:
                    return self._refuse("set_state(0) before motion_enable(True)", -2)
                if self._pending_mode is not None:
                    if self._pending_mode != self._mode:
                        self._halt()
                    self._mode, self._pending_mode = self._pending_mode, None
                    self._last_position = _matrix_pose(self._T)
                self._state = MOVING if self._busy() else READY
            elif state == 3:
                if self._state in (MOVING, READY):
                    self._state = PAUSED
            elif state == 4:
                if self._v > 20.0 or self._t < self._servo_until:
                    self.violations.append(f"set_state(4) stopped the arm abruptly at {self._v:.0f} mm/s")
                self._halt()
                self._state = STOPPED
            else:
                return self._refuse(f"set_state({state}): use 0, 3 or 4", 12)
            return 0

    def get_state(self):
        return 0, self._state

    def get_cmdnum(self):
        return 0, len(self._queue)

    def get_err_warn_code(self, show=False, lang="en"):
        return 0, [self._error, self._warn]

    def clean_error(self):
        self._log("clean_error")
        with self._lock:
            self._error = 0
            self._enabled = False      # the SDK: enable motion and set the state again after this
            self._state = STOPPED
            return 0

    def clean_warn(self):
        self._log("clean_warn")
        self._warn = 0
        return 0

    def emergency_stop(self):
        self._log("emergency_stop")
        with self._lock:
            self._halt()
            self._state = STOPPED
            self._enabled = True
            if not self._error:
                self._state = READY
            return 0

    # configuration ------------------------------------------------------------------------------------
    def set_tcp_offset(self, offset, is_radian=None, **kwargs):
        self._log("set_tcp_offset", offset=list(offset), is_radian=is_radian)
        with self._lock:
            if self._busy():
                self.violations.append("set_tcp_offset while the arm moves")
            self._tcp_offset = _pose_matrix(self._in_pose(offset, is_radian))
            self._T = self._fk(self._q)
            self._last_position = _matrix_pose(self._T)
            return 0

    def set_reduced_tcp_boundary(self, boundary):
        self._log("set_reduced_tcp_boundary", boundary=list(boundary))
        b = [float(v) for v in boundary]
        if len(b) != 6 or b[0] <= b[1] or b[2] <= b[3] or b[4] <= b[5]:
            return self._refuse(f"set_reduced_tcp_boundary({b}): want [x_max, x_min, y_max, y_min, "
                                "z_max, z_min] in mm with each max above its min", 12)
        self._boundary_pending = b
        return 0

    def set_reduced_max_tcp_speed(self, speed):
        self._log("set_reduced_max_tcp_speed", speed=speed)
        self._reduced_speed = float(speed)
        return 0

    def set_reduced_mode(self, on):
        self._log("set_reduced_mode", on=on)
        with self._lock:
            self._reduced = bool(on)
            if on and self._boundary_pending is not None:
                self._boundary = list(self._boundary_pending)
            return 0

    def set_fence_mode(self, on):
        self._log("set_fence_mode", on=on)
        self._fence = bool(on)
        return 0

    def get_reduced_states(self, is_radian=None):
        b = self._boundary or [0.0] * 6
        return 0, [int(self._reduced), b, self._reduced_speed, 0.0, [], int(self._fence), 0]

    # motion -----------------------------------------------------------------------------------------
    def set_position(self, x=None, y=None, z=None, roll=None, pitch=None, yaw=None, radius=None, speed=None,
                     mvacc=None, mvtime=None, relative=False, is_radian=None, wait=False, timeout=None, **kwargs):
        self._log("set_position", x=x, y=y, z=z, roll=roll, pitch=pitch, yaw=yaw, radius=radius, speed=speed,
                  mvacc=mvacc, relative=relative, is_radian=is_radian, wait=wait)
        with self._lock:
            code = self._check_motion("set_position", (0, 7))
            if code:
                return code
            rad = self._default_is_radian if is_radian is None else is_radian
            given = [x, y, z, *(np.degrees(a) if (a is not None and rad) else a for a in (roll, pitch, yaw))]
            base = self._last_position
            pose = [(b + g if relative else g) if g is not None else b for b, g in zip(base, given, strict=True)]
            speed = self._last_speed if speed is None else float(speed)
            mvacc = self._last_acc if mvacc is None else float(mvacc)
            if speed <= 0 or mvacc <= 0:
                return self._refuse(f"set_position speed {speed} and mvacc {mvacc} must be positive", 12)
            limit = min(MAX_TCP_SPEED, self._reduced_speed) if self._reduced else MAX_TCP_SPEED
            if len(self._queue) >= self.cache_limit:
                self._warn = 11
                return self._refuse(f"set_position beyond the command cache ({self.cache_limit}): dropped", 2)
            goal = _pose_matrix(pose)
            if self._fault_at(goal, "set_position target"):
                return 1
            if self._mode == 7:
                self._queue.clear()
            self._queue.append(_Move(goal, min(speed, limit), mvacc, -1.0 if radius is None else float(radius)))
            self._last_position, self._last_speed, self._last_acc = pose, speed, mvacc
            self._state = MOVING
        if wait:
            self._wait_until(lambda: not self._queue, timeout or 60.0)
        return 0

    def set_servo_cartesian(self, mvpose, speed=None, mvacc=None, mvtime=0, is_radian=None,
                            is_tool_coord=False, **kwargs):
        self._log("set_servo_cartesian", mvpose=list(mvpose), is_radian=is_radian, is_tool_coord=is_tool_coord)
        with self._lock:
            code = self._check_motion("set_servo_cartesian", (1,))
            if code:
                return code
            step = _pose_matrix(self._in_pose(mvpose, is_radian))
            target = self._T @ step if is_tool_coord else step
            moved_mm = 1000.0 * np.linalg.norm(target[:3, 3] - self._T[:3, 3])
            turned = np.degrees(Rotation.from_matrix(self._T[:3, :3].T @ target[:3, :3]).magnitude())
            if moved_mm > self.servo_max_step_mm or turned > self.servo_max_step_deg:
                self._fault(60, f"servo step of {moved_mm:.1f} mm / {turned:.1f} deg exceeds "
                                f"{self.servo_max_step_mm} mm / {self.servo_max_step_deg} deg")
                return 1
            if self._fault_at(target, "servo target") or not self._move_to(target):
                return 1
            self._servo_until = self._t + 2 * self.report_period
            self._state = MOVING
            return 0

    def set_servo_angle_j(self, angles, speed=None, mvacc=None, mvtime=None, is_radian=None, **kwargs):
        self._log("set_servo_angle_j", angles=list(angles), is_radian=is_radian)
        with self._lock:
            code = self._check_motion("set_servo_angle_j", (1,))
            if code:
                return code
            q = self._in_joints(angles, is_radian)
            if np.degrees(np.max(np.abs(q - self._q))) > self.servo_max_step_deg:
                self._fault(60, "joint servo step too large")
                return 1
            if self._set_joints(q):
                self._servo_until = self._t + 2 * self.report_period
                self._state = MOVING
            return 0

    def vc_set_joint_velocity(self, speeds, is_radian=None, is_sync=True, duration=-1, **kwargs):
        self._log("vc_set_joint_velocity", speeds=list(speeds), is_radian=is_radian, duration=duration)
        with self._lock:
            code = self._check_motion("vc_set_joint_velocity", (4,))
            if code:
                return code
            w = self._in_joints(speeds, is_radian)
            if np.degrees(np.max(np.abs(w))) > MAX_JOINT_SPEED:
                self._fault(24, "joint velocity over the controller's limit")
                return 1
            return self._start_velocity(w, duration)

    def vc_set_cartesian_velocity(self, speeds, is_radian=None, is_tool_coord=False, duration=-1, **kwargs):
        self._log("vc_set_cartesian_velocity", speeds=list(speeds), is_radian=is_radian, duration=duration)
        with self._lock:
            code = self._check_motion("vc_set_cartesian_velocity", (5,))
            if code:
                return code
            rad = self._default_is_radian if is_radian is None else is_radian
            v = np.asarray(speeds[:6], dtype=float)
            if np.linalg.norm(v[:3]) > MAX_TCP_SPEED:
                self._fault(24, "Cartesian velocity over the controller's limit")
                return 1
            w = v[3:] if rad else np.radians(v[3:])
            if is_tool_coord:
                v = np.concatenate([self._T[:3, :3] @ v[:3], self._T[:3, :3] @ w])
            else:
                v = np.concatenate([v[:3], w])
            v[:3] /= 1000.0
            return self._start_velocity(v, duration)

    def drag(self, joints_rad) -> None:
        """Test helper: a person moves the arm by hand (only in mode 2, joint teaching)."""
        with self._lock:
            if self._mode != 2 or self._state == STOPPED:
                self.violations.append(f"arm dragged by hand in mode {self._mode}, state {self._state}")
                return
            self._set_joints(np.asarray(joints_rad, dtype=float))

    def get_position(self, is_radian=None):
        return (0, self._out_pose(self._T, is_radian)) if self._connected else (-1, None)

    def get_servo_angle(self, servo_id=None, is_radian=None):
        if not self._connected:
            return -1, None
        angles = self._out_joints(is_radian)
        return (0, angles) if servo_id in (None, 8) else (0, angles[servo_id - 1])

    # gripper ----------------------------------------------------------------------------------------
    def set_gripper_enable(self, enable, **kwargs):
        self._log("set_gripper_enable", enable=enable)
        self._gripper_enabled = bool(enable)
        return 0

    def set_gripper_mode(self, mode, **kwargs):
        self._log("set_gripper_mode", mode=mode)
        return 0 if mode == 0 else self._refuse(f"set_gripper_mode({mode}): only 0 (location)", 12)

    def set_gripper_speed(self, speed, **kwargs):
        self._log("set_gripper_speed", speed=speed)
        self._gripper_speed = float(speed)
        return 0

    def get_gripper_position(self, **kwargs):
        return (0, float(round(self._gripper, 2))) if self._connected else (-1, None)

    def set_gripper_position(self, pos, wait=False, speed=None, auto_enable=False, timeout=None, **kwargs):
        wait_motion = kwargs.get("wait_motion", True)
        self._log("set_gripper_position", pos=pos, wait=wait, speed=speed, auto_enable=auto_enable,
                  wait_motion=wait_motion)
        if not self._connected:
            return -1
        if wait_motion and self._busy():
            self.violations.append("set_gripper_position waited for the arm to stop (wait_motion=True)")
            self._wait_until(lambda: not self._busy(), 10.0)
        with self._lock:
            if auto_enable:
                self._gripper_enabled = True
            if not self._gripper_enabled:
                self.violations.append("set_gripper_position with the gripper not enabled: it did not move")
                return 0
            if not GRIPPER_RANGE[0] <= pos <= GRIPPER_RANGE[1]:
                return self._refuse(f"gripper position {pos} outside {GRIPPER_RANGE}", 12)
            if speed is not None:
                self._gripper_speed = float(speed)
            self._gripper_target = float(pos)
        if wait:
            self._wait_until(lambda: abs(self._gripper - self._gripper_target) < 1 or self._gripper_stalled(),
                             timeout or 10.0)
        return 0

    # callbacks --------------------------------------------------------------------------------------
    def register_report_callback(self, callback=None, report_cartesian=True, report_joints=True,
                                 report_state=True, report_error_code=True, report_warn_code=True,
                                 report_mtable=True, report_mtbrake=True, report_cmd_num=True):
        keys = [k for k, on in (("cartesian", report_cartesian), ("joints", report_joints),
                                ("state", report_state), ("error_code", report_error_code),
                                ("warn_code", report_warn_code), ("mtable", report_mtable),
                                ("mtbrake", report_mtbrake), ("cmdnum", report_cmd_num)) if on]
        return self._register("report", (callback, keys))

    def register_report_location_callback(self, callback=None, report_cartesian=True, report_joints=True):
        keys = [k for k, on in (("cartesian", report_cartesian), ("joints", report_joints)) if on]
        return self._register("location", (callback, keys))

    def register_error_warn_changed_callback(self, callback=None):
        return self._register("error_warn", callback)

    def register_state_changed_callback(self, callback=None):
        return self._register("state", callback)

    def register_mode_changed_callback(self, callback=None):
        return self._register("mode", callback)

    def register_cmdnum_changed_callback(self, callback=None):
        return self._register("cmdnum", callback)

    def release_report_callback(self, callback=None):
        return self._release("report", callback)

    def release_report_location_callback(self, callback=None):
        return self._release("location", callback)

    def release_error_warn_changed_callback(self, callback=None):
        return self._release("error_warn", callback)

    def release_state_changed_callback(self, callback=None):
        return self._release("state", callback)

    def release_mode_changed_callback(self, callback=None):
        return self._release("mode", callback)

    def release_cmdnum_changed_callback(self, callback=None):
        return self._release("cmdnum", callback)

    # test controls ----------------------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        """Advance the controller by `dt` seconds and send a report (for `realtime=False`)."""
        with self._lock:
            self._step(dt)
        self._report()

    def inject_error(self, code: int) -> None:
        """The controller raises error `code` now (an E-stop, a collision, ...)."""
        with self._lock:
            self._fault(code, "injected")

    @property
    def pose_m(self) -> tuple[np.ndarray, np.ndarray]:
        """The TCP position (m) and orientation (xyzw), for test assertions."""
        return self._T[:3, 3].copy(), Rotation.from_matrix(self._T[:3, :3]).as_quat()

    @property
    def joints_rad(self) -> np.ndarray:
        return self._q.copy()

    @property
    def boundary(self) -> list[float] | None:
        """The active safety boundary [x_max, x_min, y_max, y_min, z_max, z_min] in mm, or None."""
        return self._boundary if self._fence else None

    @property
    def tcp_offset(self) -> list[float]:
        return _matrix_pose(self._tcp_offset)

    # internals --------------------------------------------------------------------------------------
    def _log(self, name: str, **args) -> None:
        self.calls.append((name, args))

    def _refuse(self, why: str, code: int) -> int:
        self.violations.append(why)
        return code

    def _check_motion(self, call: str, modes: tuple[int, ...]) -> int:
        if not self._connected:
            return -1
        if self._error:
            return self._refuse(f"{call} with uncleared error C{self._error}", 1)
        if not self._enabled:
            return self._refuse(f"{call} before motion_enable(True)", -2)
        if self._state in (PAUSED, STOPPED):
            return self._refuse(f"{call} in state {self._state}: call set_state(0) first", 9)
        if self._mode not in modes:
            return self._refuse(f"{call} needs mode {' or '.join(map(str, modes))} but the mode is {self._mode}"
                                + (" (set_mode takes effect at set_state(0))" if self._pending_mode in modes else ""),
                                9)
        return 0

    def _fault(self, code: int, why: str) -> None:
        self.violations.append(f"controller error C{code}: {why}")
        self._error = code
        self._halt()
        self._state = STOPPED

    def _fault_at(self, T: np.ndarray, what: str) -> bool:
        """Raise C35 when `T` is outside the active safety boundary."""
        b = self.boundary
        if b is None:
            return False
        x, y, z = 1000.0 * T[:3, 3]
        if b[1] <= x <= b[0] and b[3] <= y <= b[2] and b[5] <= z <= b[4]:
            return False
        self._fault(35, f"{what} ({x:.1f}, {y:.1f}, {z:.1f}) mm outside the boundary {b}")
        return True

    def _halt(self) -> None:
        self._queue.clear()
        self._v = 0.0
        self._servo_until = -1.0
        self._velocity = np.zeros(6)

    def _busy(self) -> bool:
        return bool(self._queue) or self._t < self._servo_until or bool(np.any(self._velocity))

    def _start_velocity(self, v: np.ndarray, duration) -> int:
        self._velocity = v
        self._velocity_until = self._t + duration if duration and duration > 0 else np.inf
        self._state = MOVING if np.any(v) else READY
        return 0

    def _fk(self, q) -> np.ndarray:
        return kinematics.joint_frames(q)[-1] @ self._tcp_offset

    def _move_to(self, T: np.ndarray) -> bool:
        """Move the TCP to `T` through IK (the controller's job); C40 when there is no solution."""
        T_kin = T @ np.linalg.inv(self._tcp_offset)
        T_kin[:3, 3] += kinematics.TCP_OFFSET * T_kin[:3, 2]
        try:
            q = kinematics.ik(T_kin[:3, 3], Rotation.from_matrix(T_kin[:3, :3]).as_quat(), self._q)
        except TrajectoryRefused as exc:
            self._fault(40, str(exc))
            return False
        return self._set_joints(q)

    def _set_joints(self, q: np.ndarray) -> bool:
        problem = kinematics.joint_limit_problem(q)
        if problem:
            self._fault(23, problem)
            return False
        self._q = q
        self._T = self._fk(q)
        return True

    def _step(self, dt: float) -> None:
        self._t += dt
        self._step_gripper(dt)
        if self._state == STOPPED:
            return
        if self._mode in (0, 7):
            self._step_moves(dt)
        elif self._mode in (4, 5) and np.any(self._velocity):
            self._step_velocity(dt)
        if self._state in (MOVING, READY):
            self._state = MOVING if self._busy() else READY

    def _step_moves(self, dt: float) -> None:
        remaining = dt
        while self._queue and remaining > 1e-12:
            move = self._queue[0]
            if move.start is None:
                move.start = self._T.copy()
                lin = 1000.0 * np.linalg.norm(move.goal[:3, 3] - move.start[:3, 3])
                rot = Rotation.from_matrix(move.start[:3, :3].T @ move.goal[:3, :3]).magnitude()
                move.length = max(lin, ROT_MM_PER_RAD * rot)
            blend = move.radius > 0 and len(self._queue) > 1
            v_end = min(move.speed, self._queue[1].speed) if blend else 0.0
            if self._state == PAUSED:
                self._v = max(0.0, self._v - move.acc * remaining)
                v_end = 0.0
            else:
                braking = np.sqrt(v_end ** 2 + 2 * move.acc * max(move.length - move.s, 0.0))
                self._v = min(self._v + move.acc * remaining, move.speed, braking)
            ds = self._v * remaining
            if move.s + ds >= move.length:
                used = (move.length - move.s) / self._v if self._v > 0 else 0.0
                move.s = move.length
                remaining -= used
                self._queue.popleft()
                self._v = v_end if self._queue else 0.0
                self._place(move, 1.0)
            else:
                move.s += ds
                remaining = 0.0
                self._place(move, move.s / move.length if move.length > 0 else 1.0)
            if self._state == PAUSED and self._v == 0.0:
                break

    def _place(self, move: _Move, frac: float) -> None:
        T = move.start.copy()
        T[:3, 3] = move.start[:3, 3] + frac * (move.goal[:3, 3] - move.start[:3, 3])
        ends = Rotation.from_matrix(np.stack([move.start[:3, :3], move.goal[:3, :3]]))
        T[:3, :3] = Slerp([0.0, 1.0], ends)(frac).as_matrix()
        if not self._fault_at(T, "TCP"):
            self._move_to(T)

    def _step_velocity(self, dt: float) -> None:
        if self._t >= self._velocity_until:
            self._velocity = np.zeros(6)
            return
        if self._mode == 4:
            self._set_joints(self._q + self._velocity * dt)
            return
        T = self._T.copy()
        T[:3, 3] += self._velocity[:3] * dt
        T[:3, :3] = (Rotation.from_rotvec(self._velocity[3:] * dt) * Rotation.from_matrix(T[:3, :3])).as_matrix()
        if not self._fault_at(T, "TCP"):
            self._move_to(T)

    def _gripper_stalled(self) -> bool:
        return self.grasp_at is not None and self._gripper_target < self.grasp_at <= self._gripper + 1e-9

    def _step_gripper(self, dt: float) -> None:
        rate = 850.0 * self._gripper_speed / 5000.0
        delta = np.clip(self._gripper_target - self._gripper, -rate * dt, rate * dt)
        self._gripper += delta
        if self.grasp_at is not None and self._gripper_target < self.grasp_at and self._gripper < self.grasp_at:
            self._gripper = self.grasp_at

    def _register(self, kind: str, entry) -> bool:
        self._log(f"register_{kind}_callback")
        self._callbacks[kind].append(entry)
        return True

    def _release(self, kind: str, callback) -> bool:
        entries = self._callbacks[kind]
        self._callbacks[kind] = [e for e in entries if callback is not None and
                                 (e[0] if isinstance(e, tuple) else e) != callback]
        return True

    def _report(self) -> None:
        """Send one report to the callbacks (outside the lock: callbacks may call back into the API)."""
        with self._lock:
            data = {"cartesian": self._out_pose(self._T, None), "joints": self._out_joints(None),
                    "state": self._state, "error_code": self._error, "warn_code": self._warn,
                    "mtable": [int(self._enabled)] * 8, "mtbrake": [int(self._enabled)] * 8,
                    "cmdnum": len(self._queue), "mode": self._mode}
            previous, self._last_report = self._last_report, data
            callbacks = {k: list(v) for k, v in self._callbacks.items()}
        for callback, keys in callbacks["report"]:
            callback({k: data[k] for k in keys})
        for callback, keys in callbacks["location"]:
            callback({k: data[k] for k in keys})
        changes = (("error_warn", ("error_code", "warn_code")), ("state", ("state",)), ("mode", ("mode",)),
                   ("cmdnum", ("cmdnum",)))
        for kind, keys in changes:
            if any(previous.get(k) != data[k] for k in keys):
                for callback in callbacks[kind]:
                    callback({k: data[k] for k in keys})

    def _run(self) -> None:
        last = time.monotonic()
        while self._connected:
            time.sleep(self.report_period)
            now = time.monotonic()
            with self._lock:
                self._step(now - last)
            last = now
            self._report()

    def _wait_until(self, done, timeout: float) -> None:
        if self._thread is None:
            return                      # nothing advances time while we wait: do not block the test
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            time.sleep(0.005)

    # units ------------------------------------------------------------------------------------------
    def _rad(self, is_radian) -> bool:
        return self._default_is_radian if is_radian is None else bool(is_radian)

    def _in_pose(self, pose, is_radian) -> list[float]:
        pose = [float(v) for v in pose[:6]]
        if len(pose) != 6:
            raise ValueError(f"a pose has 6 values (x, y, z, roll, pitch, yaw), got {pose}")
        return pose[:3] + (list(np.degrees(pose[3:])) if self._rad(is_radian) else pose[3:])

    def _out_pose(self, T, is_radian) -> list[float]:
        pose = _matrix_pose(T)
        return pose[:3] + ([float(v) for v in np.radians(pose[3:])] if self._rad(is_radian) else pose[3:])

    def _in_joints(self, angles, is_radian) -> np.ndarray:
        q = np.asarray(list(angles)[:6], dtype=float)
        return q if self._rad(is_radian) else np.radians(q)

    def _out_joints(self, is_radian) -> list[float]:
        q = self._q if self._rad(is_radian) else np.degrees(self._q)
        return [float(v) for v in q] + [0.0]
