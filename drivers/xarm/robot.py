"""The real xArm6 with its gripper over xarm-python-sdk (the optional extra `real`).

SI units stop at this package's edge: the SDK gets millimetres and degrees. This module keeps the
connection, the controller's configuration, its health and state, and where motions start; every path
is timed at the servo period by `execution.time_path` (the one timing policy of all drivers), and how
the timed path is sent is one of two strategies chosen once, `ServoStream` (`stream.py`, mode 1, the default)
or `WaypointFeed` (`feed.py`, mode 0, the thesis' blended waypoints); the gripper has its own thread
(`gripper_worker.py`).

At connect the driver reads the controller afresh (pose, joints, error, state: the SDK's properties are
caches filled by reports), refuses an arm that is moving, paused or outside the workspace box (judged
from its joints, whatever TCP offset the controller has stored), leaves an arm in error alone
(`recover()` arms it) and otherwise arms it:

1. motion enabled, the configuration that resets the controller written first, each reset waited out:
   collision sensitivity (at rest in state 4, where the SDK's own wait returns at once), then in mode 0
   and ready the payload and the TCP offset (a vendor maintainer: "collision sensitivity, operation
   mode, payload or TCP offset modification will trigger a system reset ... going to mode 0 and
   setting state to 5", xArm-Python-SDK issue #107);
2. the controller's own safety boundary from the same `Limits` the trajectories are checked against
   (reduced TCP boundary, reduced TCP and joint speeds with a margin, fence mode), its self-collision
   detection with the gripper's model, the gripper;
3. the execution's mode, confirmed by fresh reads; then the reported TCP is checked against the
   gripper's TCP computed from the joints (a wrong offset is refused).

Interruptions. The controller serves several clients and obeys a safeguard input and the pendant, so
the arm can stop obeying this driver at any time. Every 100 Hz report is judged: a pause (state 3), a
stop (4 or 6, when it is no controller error), a reset (5), another mode, or a pose that none of the
driver's recent targets explains (another commander) that the driver did not cause ends the running
motion at once ("interrupted", naming the cause), latches the interruption in `state().error`, and
refuses motions until `recover()`: the driver never re-arms an arm someone else stopped. A pause in
servo mode is answered by sending the measured pose as the latest target, so that a resume by anyone
moves nothing (the controller goes at once to the latest target it received: xArm-Python-SDK issue #80);
another commander is answered with a stop (state 4). No report for LINK_LOST_S is a lost link.

The API is built with `check_is_pause=False`: the SDK's own pause wait (`wait_until_not_pause`) has no
timeout and is woken only by this process's own `set_state` with the 100 Hz report, so a gripper call
during someone else's pause blocked until then; pauses are the driver's business here.
"""

from __future__ import annotations

import atexit
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from bt_runtime.util.errors import UserError

from .. import gripper, kinematics
from ..execution import Fit, TcpTrajectory, as_path, plan_move, time_path
from ..robot import (
    Interrupted,
    Limits,
    Motion,
    Robot,
    RobotError,
    RobotState,
    TrajectoryLike,
    TrajectoryRefused,
    pose_gap,
)
from .arm_model import arm_limits, reduced_joint_speed
from .errors import check, controller_error, describe_error, describe_warning, sdk_code
from .gripper_worker import GripperWorker, gripper_reply
from .sdk import MOVING_STATES, Mode, State
from .units import from_sdk_pose, to_sdk_poses
from .waypoints import Thinning

log = logging.getLogger("drivers.xarm")

STREAM, WAYPOINTS = "stream", "waypoints"
RATE_HZ = 150.0
MAX_QUEUED = 32               # set_position commands kept in the controller's cache (the SDK allows 512)
SETTLE_S = 0.5                # a motion waits this long for the arm to settle on the last commanded pose
REPORT_MAX_AGE = 0.1          # s: a newer report than this is needed to start a motion
LINK_LOST_S = 0.2             # no report for this long (100 Hz expected): the link is lost
HEALTH_HZ = 20.0              # error/warning poll (the 100 Hz report does not carry them)
WATCH_S = 0.005               # how often the link is checked
SDK_TIMEOUT_S = 1.0           # the SDK waits this long for a reply (its default is 2 s)
CONNECT_TIMEOUT_S = 10.0      # the SDK's connect, version check included (about 0.1 s on the emulator)
RESET_WAIT_S = 0.5            # how long a configuration write's reset (state 5) is waited for
HOLD_CHECK_S = 0.1            # after arming, the state must stay ready this long (a late reset shows)
OWN_GRACE_S = 0.05            # reports this soon after the driver's own state change are not judged
FOREIGN_GAP_M = 0.004         # the reported TCP this far from every recent target: another commander
RECENT_TARGETS = 75           # targets a report is compared with (0.5 s at 150 Hz: a report delayed by a loaded
                              # host, 160 ms of them once read as another commander, 4.2 mm from the last 24)
TCP_CHECK_M = 0.005           # the reported TCP and the gripper's TCP from the joints may differ this much
REDUCED_SPEED_MARGIN = 1.5    # controller's reduced TCP speed = this x Limits.max_tcp_speed
GRIPPER_MASS_KG = 0.82        # UFACTORY xArm Gripper (datasheet figure; check it on the real tool)
GRIPPER_COG_MM = (0.0, 0.0, 48.0)
COLLISION_SENSITIVITY = 3     # the controller's default, set explicitly
TOOL_MODEL_XARM_GRIPPER = 1   # `set_collision_tool_model(1)`: the xArm Gripper in the self-collision model
GRIPPER_SPEED = 3000          # r/min
POLL_S = 0.005
DEFAULT_LIMITS = Limits()  # frozen, so one shared default is safe
JOIN_TIMEOUT_S = 3.0

# interruption kinds (`Interrupted.kind`)
PAUSED, STOPPED, RECONFIGURED, FOREIGN, LINK = "paused", "stopped", "reconfigured", "foreign", "link"
_STOPPED_BY_SOMEONE = ("the xArm was stopped by someone else (state 4: a stop input, xArm Studio, the pendant or "
                       "another program): its commands were dropped")
C_SERVO_SPEED = 60            # the controller's servo linear speed error
NOT_READY = 9                 # the SDK's code for a command refused in a state not ready to move
_HOW_TO_GO_ON = "when the cell is safe, re-arm it (recover(); a tree run: --on-interrupt ask, docs/xarm.md)"


def _sdk_factory(ip: str):
    try:
        from xarm.wrapper import XArmAPI
    except ImportError:
        raise UserError(f"cannot drive the xArm at {ip}: xarm-python-sdk is not installed "
                        "(pip install 'bt-runtime[real]')") from None
    return XArmAPI(ip, is_radian=False, report_type="real", check_is_pause=False, do_not_open=True)


@dataclass(frozen=True)
class Interruption:
    """Why the arm stopped obeying this driver (latched until `recover()`)."""

    kind: str
    message: str


class XArmRobot(Robot):
    """The xArm6 at `ip`. `api_factory(ip)` builds the SDK object (default: `xarm.wrapper.XArmAPI`)."""

    def __init__(self, ip: str, limits: Limits = DEFAULT_LIMITS, api_factory: Callable | None = None, *,
                 execution: str = STREAM, rate_hz: float = RATE_HZ, max_queued: int = MAX_QUEUED,
                 gripper_speed: float = GRIPPER_SPEED, thinning: Thinning | None = None):
        from .feed import WaypointFeed
        from .stream import ServoStream

        strategies = {STREAM: ServoStream, WAYPOINTS: lambda robot: WaypointFeed(robot, thinning or Thinning())}
        if execution not in strategies:
            raise UserError(f"xArm execution must be '{STREAM}' or '{WAYPOINTS}', not {execution!r}")
        if thinning is not None and execution != WAYPOINTS:
            raise UserError("--blend-radius, --dist-min-mm and --dist-min-deg apply to --execution waypoints")
        if not 100.0 <= rate_hz <= 250.0:
            raise UserError(f"xArm streaming rate must be 100 to 250 Hz, not {rate_hz}")
        self.ip, self.execution = ip, execution
        self.dt = 1.0 / rate_hz
        self.max_queued = max_queued
        self.gripper_speed = gripper_speed
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self.cancelled = threading.Event()
        self._closing = threading.Event()
        self._check_health = threading.Event()  # wakes the health thread at once (a stop seen in a report)
        self._motion: Motion | None = None
        self._thread: threading.Thread | None = None
        self.commanded: tuple[np.ndarray, np.ndarray] | None = None   # where the arm was last commanded
        self._targets: deque | None = deque(maxlen=RECENT_TARGETS)    # recent target positions; None: unknown
        self.streaming = False
        self.slot = threading.Event()          # set right after each servo command: side I/O goes then
        self._closed = False
        self._armed = False                    # configured and obeying: reports are judged
        self._interruption: Interruption | None = None
        self._own = 0                          # the driver's own state changes in progress
        self._own_until = 0.0
        self._free_drive = False
        self._reports = 0
        self._report_time = -np.inf
        self._error_code = self._warn_code = 0
        self.gripper_opening = 0.0
        self._api = self._open(ip, api_factory or _sdk_factory)
        try:
            self._api.set_timeout(SDK_TIMEOUT_S)
            self._rad = bool(getattr(self._api, "default_is_radian", False))
            self.limits = arm_limits(limits, getattr(self._api, "axis", None), getattr(self._api, "device_type", None),
                                     getattr(self._api, "sn", None), ip)
            log.info("xArm at %s: %s-axis type %s, serial %s, firmware %s; joint ranges %s deg", ip,
                     getattr(self._api, "axis", "?"), getattr(self._api, "device_type", "?"),
                     getattr(self._api, "sn", "?"), getattr(self._api, "version", "?"),
                     np.round(np.degrees(self.limits.joint_limits), 1).tolist())
            self._strategy = strategies[execution](self)
            self._read_initial()
            self._api.register_report_callback(self._on_report)
            self.gripper_worker = GripperWorker(self)
            if self._error_code:
                log.warning("the xArm at %s is in error %s: not arming it (fix the cause, then recover())",
                            ip, describe_error(self._error_code))
            else:
                self._arm()
        except BaseException:
            if hasattr(self, "gripper_worker"):
                self.gripper_worker.close()
            self._api.disconnect()
            raise
        for name, watch in (("xarm-health", self._poll_health), ("xarm-link", self._watch_link)):
            threading.Thread(target=watch, name=name, daemon=True).start()
        atexit.register(self.close)

    # connection and set-up --------------------------------------------------------------------------
    @staticmethod
    def _open(ip: str, factory: Callable):
        """The SDK object for `ip`, connected within CONNECT_TIMEOUT_S: the SDK's own connect retries for
        good against something that answers but is no xArm controller (it never gets a version)."""
        try:
            api = factory(ip)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"cannot connect to the xArm at {ip}: {exc}") from None
        if not getattr(api, "connected", False):
            failure: list[BaseException] = []

            def connect() -> None:
                try:
                    api.connect()
                except Exception as exc:  # noqa: BLE001 - reported below, naming the address
                    failure.append(exc)
            thread = threading.Thread(target=connect, name="xarm-connect", daemon=True)
            thread.start()
            thread.join(CONNECT_TIMEOUT_S)
            if thread.is_alive():
                api.disconnect()   # its sockets closed, the SDK's retries fail and the thread ends
                raise UserError(f"cannot connect to the xArm at {ip}: something answers there, but did not finish "
                                f"the SDK's connect within {CONNECT_TIMEOUT_S:g} s (is {ip} an xArm control box?)")
            if failure:
                raise UserError(f"cannot connect to the xArm at {ip}: {failure[0]}")
        if not getattr(api, "connected", False):
            raise UserError(f"cannot connect to the xArm at {ip}: no answer (check the network cable, the IP "
                            "address and that the control box is switched on)")
        return api

    def _read_initial(self) -> None:
        """Pose, joints, error and state read synchronously (the SDK's properties are not filled yet)."""
        self._position, self._orientation = self._read_pose()
        self._joints = self._read_joints()
        self._read_health(required=True)
        code, state = self._api.get_state()
        if code:
            raise UserError(f"the xArm at {self.ip} answers but reports no state (SDK code {code})")
        self._state, self._cmdnum = int(state), 0
        if self._state in MOVING_STATES:
            raise UserError(f"the xArm at {self.ip} is moving (another program commands it): stop it first")
        if self._state == State.PAUSED:
            raise UserError(f"the xArm at {self.ip} is paused (state 3: a safeguard input, the pendant, xArm Studio "
                            "or another program): release the pause there, or stop the arm (state 4), then connect")
        tcp, _ = kinematics.fk(self._joints)   # the gripper's TCP, whatever offset the controller has stored
        lo, hi = np.asarray(self.limits.workspace_min), np.asarray(self.limits.workspace_max)
        if np.any(tcp < lo) or np.any(tcp > hi):
            raise UserError(f"the xArm's gripper TCP at {np.round(1000 * tcp).tolist()} mm is outside the workspace "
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
        """Configure the controller and enable it in the strategy's mode (connect and recover): the
        settings that reset the controller first, each reset waited out, the mode last and confirmed."""
        api = self._api
        with self.own_change():
            if api.warn_code:
                api.clean_warn()
            self._check(api.motion_enable(True), "motion_enable(True)")
            self.set_state(State.STOPPED)   # drops whatever was queued, before anything is written
            # in state 4 the SDK's wait before the write returns at once; the SDK then calls set_state(0) itself
            self._check(api.set_collision_sensitivity(COLLISION_SENSITIVITY, wait=False), "set_collision_sensitivity")
            self._wait_reset("set_collision_sensitivity")
            for call, write in (
                    ("set_tcp_load", lambda: api.set_tcp_load(GRIPPER_MASS_KG, list(GRIPPER_COG_MM), wait=False)),
                    ("set_tcp_offset", lambda: api.set_tcp_offset([0, 0, 1000.0 * kinematics.TCP_OFFSET, 0, 0, 0],
                                                                  is_radian=False, wait=False))):
                self._switch(Mode.POSITION)   # the payload is a queued (motion) command: mode 0, ready
                self._check(write(), call)
                self._wait_reset(call)
            self._configure()
            self._switch(self._strategy.mode, hold=HOLD_CHECK_S)
        self._check_tcp()
        with self._lock:
            self.commanded = (self._position.copy(), self._orientation.copy())
            self._targets = deque([self.commanded[0]], maxlen=RECENT_TARGETS)
            self._armed = True

    def _configure(self) -> None:
        """The controller's own safety boundary and reduced speeds from `limits`, its self-collision
        detection, the gripper (none of these resets the controller)."""
        api, lim = self._api, self.limits
        lo, hi = 1000.0 * np.asarray(lim.workspace_min), 1000.0 * np.asarray(lim.workspace_max)
        boundary = [float(v) for v in (hi[0], lo[0], hi[1], lo[1], hi[2], lo[2])]
        steps = (
            ("set_reduced_tcp_boundary", lambda: api.set_reduced_tcp_boundary(boundary)),
            ("set_reduced_max_tcp_speed",
             lambda: api.set_reduced_max_tcp_speed(1000.0 * lim.max_tcp_speed * REDUCED_SPEED_MARGIN)),
            ("set_reduced_max_joint_speed", lambda: api.set_reduced_max_joint_speed(reduced_joint_speed(lim),
                                                                                    is_radian=True)),
            ("set_reduced_joint_range", lambda: api.set_reduced_joint_range(
                [float(v) for pair in lim.joint_limits for v in pair], is_radian=True)),
            ("set_reduced_mode", lambda: api.set_reduced_mode(True)),
            ("set_fence_mode", lambda: api.set_fence_mode(True)),
            ("set_collision_tool_model", lambda: api.set_collision_tool_model(TOOL_MODEL_XARM_GRIPPER)),
            ("set_self_collision_detection", lambda: api.set_self_collision_detection(True)),
            ("set_gripper_mode", lambda: api.set_gripper_mode(0)),
            ("set_gripper_enable", lambda: api.set_gripper_enable(True)),
        )
        for name, call in steps:
            self._check(call(), name)
        code, states = api.get_reduced_states(is_radian=True)
        if sdk_code(code) == 0:
            log.info("xArm reduced mode %s, boundary %s mm, TCP speed %s mm/s, joint speed %s rad/s", *states[:4])
        self.gripper_opening = self._read_gripper()

    def _read_gripper(self) -> float:
        code, position = gripper_reply(self._api.get_gripper_position())
        self._check(code, "get_gripper_position")
        if position is None:
            raise UserError(f"the xArm at {self.ip} answers but its gripper reports no position (SDK code {code}): "
                            "check the gripper cable and its baud rate")
        return float(position)

    def _check_tcp(self) -> None:
        """The TCP the controller reports is the gripper's, computed from its joints (the offset took)."""
        position, _ = self._read_pose()
        expected, _ = kinematics.fk(self._read_joints())
        gap = float(np.linalg.norm(position - expected))
        log.info("xArm TCP %.1f mm from the gripper's TCP computed from the joints", 1000 * gap)
        if gap > TCP_CHECK_M:
            raise UserError(f"the xArm at {self.ip} reports its TCP {1000 * gap:.0f} mm from the gripper's TCP "
                            "computed from its joints: the TCP offset did not take (check it in xArm Studio)")

    def _wait_state(self, states: set[int], what: str, timeout: float = RESET_WAIT_S,
                    required: bool = True) -> bool:
        """Poll the state afresh until it is one of `states`; RobotError after `timeout` if `required`."""
        deadline = time.monotonic() + timeout
        while True:
            code, state = self._api.get_state()
            if code == 0:
                with self._lock:
                    self._state = int(state)
                if state in states:
                    return True
            if time.monotonic() > deadline:
                if required:
                    raise RobotError(f"the xArm is not {what} after {timeout} s (state {state}, SDK code {code})")
                return False
            time.sleep(POLL_S)

    def _wait_reset(self, call: str) -> None:
        """Wait for the system reset (state 5) a configuration write causes; a controller that does not
        reset (or did before the first read) is logged, and the mode set afterwards is confirmed anyway."""
        if not self._wait_state({State.MODE_CHANGE}, "reset", required=False):
            log.info("no system reset (state 5) seen within %s s of %s", RESET_WAIT_S, call)

    def set_state(self, state: State) -> None:
        with self.own_change():
            self._check(self._api.set_state(state), f"set_state({int(state)})")

    def _switch(self, mode: Mode, hold: float = 0.0) -> None:
        """Switch the controller to `mode` (it takes effect at set_state(START)), confirm it with fresh reads
        and, with `hold`, that it stays ready that long (a reset landing late shows as state 5)."""
        api = self._api
        with self.own_change():
            self._check(api.set_mode(mode), f"set_mode({int(mode)})")
            self.set_state(State.START)
            deadline = time.monotonic() + 2.0
            with self._lock:
                seen = self._reports
            while api.mode != mode or self._reports_since(seen) < 2:   # the mode as reports show it, afresh
                if time.monotonic() > deadline:
                    raise RobotError(f"the xArm did not switch to mode {mode} (still {api.mode})")
                time.sleep(POLL_S)
            end = time.monotonic() + hold
            while True:
                code, state = api.get_state()   # the SDK masks set_state's refusals: ask the controller
                self._read_health()
                if self._error_code:
                    raise controller_error(self._error_code, f"the xArm refused mode {mode}")
                if code or state not in (State.MOVING, State.READY) or api.mode != mode:
                    raise RobotError(f"the xArm is not ready in mode {mode} (mode {api.mode}, state {state}, "
                                     f"SDK code {code})")
                with self._lock:
                    self._state = state
                if time.monotonic() >= end:
                    return
                time.sleep(POLL_S)

    def _reports_since(self, count: int) -> int:
        with self._lock:
            return self._reports - count

    def _check(self, ret, call: str) -> None:
        code = sdk_code(ret)
        if code and not self._api.connected:
            raise RobotError(f"{call}: lost the connection to the xArm at {self.ip} (SDK code {code})", code=code)
        if code:
            self._read_health()   # name the controller's error, not the SDK's "uncleared error"
        if code == NOT_READY and not self._error_code:
            self._judge_afresh()   # someone changed the state since the last report: name who
        check(code, call, self._error_code, self._warn_code)

    def _judge_afresh(self) -> None:
        """Judge the controller's state read synchronously (a command was refused before a report showed
        why); an interruption it reveals is raised."""
        code, state = self._api.get_state()
        if code:
            return
        with self._lock:
            self._state = int(state)
            verdict = self._judge(self._state, self._api.mode) if self._judging() else None
        if verdict == STOPPED:
            self.interrupt(STOPPED, _STOPPED_BY_SOMEONE)
        elif verdict is not None:
            self.interrupt(*verdict)
        self.check_running()

    @contextmanager
    def own_change(self) -> Iterator[None]:
        """The driver changes the controller's state or mode itself: the reports showing it are not judged
        (nor, for OWN_GRACE_S, those still on their way)."""
        with self._lock:
            self._own += 1
        try:
            yield
        finally:
            with self._lock:
                self._own -= 1
                self._own_until = time.monotonic() + OWN_GRACE_S

    # reports, health and interruptions -----------------------------------------------------------------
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
            verdict = self._judge(self._state, self._api.mode) if self._judging() else None
        if verdict == STOPPED:
            self._check_health.set()   # a controller error or someone's stop: the health thread tells
        elif verdict is not None:
            self.interrupt(*verdict)

    def _judging(self) -> bool:
        """(The lock held.) Whether the controller's state is judged now: the arm armed, and no change of
        the driver's own in progress or just made."""
        return self._armed and self._own == 0 and time.monotonic() >= self._own_until

    def _judge(self, state: int, mode: int) -> tuple[str, str] | str | None:
        """What a report (with the lock held) says about someone else: an interruption (kind, message),
        STOPPED when the health read must tell an error from an operator's stop, or None."""
        if state == State.PAUSED:
            return PAUSED, ("the xArm was paused by someone else (state 3: a safeguard input, the pendant, xArm "
                            "Studio or another program); it holds where it stopped")
        if state in (State.STOPPED, State.DECELERATING):
            return STOPPED
        if state == State.MODE_CHANGE:
            return RECONFIGURED, ("the xArm was reconfigured by someone else (state 5: a mode, TCP offset, payload "
                                  "or sensitivity change): its commands were dropped")
        expected = Mode.TEACH if self._free_drive else self._strategy.mode
        if mode != expected:
            return RECONFIGURED, f"someone else switched the xArm to mode {mode} (this driver uses mode {expected})"
        if self._free_drive or self._targets is None:
            return None
        gap = min(float(np.linalg.norm(self._position - p)) for p in self._targets)
        if gap > FOREIGN_GAP_M:
            return FOREIGN, (f"another program is commanding the xArm: its TCP is {1000 * gap:.1f} mm from every "
                             "target this driver sent")
        return None

    def interrupt(self, kind: str, message: str) -> None:
        """Latch an interruption and end the running motion with it at once."""
        with self._lock:
            if self._interruption is not None:
                return
            self._interruption = Interruption(kind, message)
            self._armed = False
            motion = self._motion
        log.warning("xArm interrupted: %s", message)
        if motion is not None:
            self.finish(motion, "interrupted", f"{message}; {_HOW_TO_GO_ON}")

    def interruption(self) -> Interruption | None:
        """The latched interruption, if any (cleared by `recover()`)."""
        with self._lock:
            return self._interruption

    def targets_unknown(self, unknown: bool) -> None:
        """While the controller plans its own path (queued moves), reports are not compared with targets."""
        with self._lock:
            self._targets = None if unknown else deque([self.commanded[0]], maxlen=RECENT_TARGETS)

    def _watch_link(self) -> None:
        """No report for LINK_LOST_S, or the connection gone, is a lost link (this thread never waits on the
        SDK's lock, which a command waiting for its reply holds for up to the SDK's timeout)."""
        while not self._closing.wait(WATCH_S):
            with self._lock:
                age, armed = time.monotonic() - self._report_time, self._armed
            if not armed:
                continue
            if not self._api.connected:
                self.interrupt(LINK, f"lost the connection to the xArm at {self.ip}")
            elif age > LINK_LOST_S:
                self.interrupt(LINK, f"no report from the xArm at {self.ip} for {age:.2f} s (network cable, "
                                      "switch or control box): the arm holds its last target, or in mode 0 may "
                                      f"finish up to {self.max_queued} queued moves")

    def _poll_health(self) -> None:
        """Error and warning codes at HEALTH_HZ, and at once when a report shows the arm stopped: a stop
        with no controller error is someone else's."""
        while not self._closing.is_set():
            asked = self._check_health.wait(1.0 / HEALTH_HZ)
            self._check_health.clear()
            if not self._api.connected or self._closing.is_set():
                continue
            if not asked:
                self.side_slot()
            try:
                self._read_health()
            except Exception:  # noqa: BLE001 - a dropped connection shows as a lost link
                log.debug("xArm health poll failed", exc_info=True)
                continue
            with self._lock:
                error, motion = self._error_code, self._motion
                stopped = self._judging() and self._state in (State.STOPPED, State.DECELERATING)
            if error:
                with self._lock:
                    newly, self._armed = self._armed, False
                if newly and error == C_SERVO_SPEED:
                    log.warning("xArm C60: [limit, commanded] linear speed %s", self._api.get_c60_error_info())
                if motion is not None:
                    self.finish(motion, "error", str(controller_error(error, "the xArm stopped")))
            elif stopped:
                self.interrupt(STOPPED, _STOPPED_BY_SOMEONE)

    def side_slot(self) -> None:
        """While a stream runs, wait for the slot right after a servo command (side I/O never delays one)."""
        if self.streaming:
            self.slot.clear()
            self.slot.wait(2 * self.dt)

    def check_running(self) -> None:
        """Raise if the arm may not go on: a controller error, a full command cache, an interruption."""
        with self._lock:
            error, warn, interruption = self._error_code, self._warn_code, self._interruption
        if error:
            raise controller_error(error, "the xArm is in error (fix the cause, then recover())")
        if warn == 11:
            raise RobotError(f"xArm warning {describe_warning(warn)}", code=warn)
        if interruption is not None:
            raise Interrupted(f"{interruption.message}; {_HOW_TO_GO_ON}", interruption.kind)

    def link_up(self) -> bool:
        """Whether commands can still reach the controller (no lost link latched)."""
        interruption = self.interruption()
        return self._api.connected and (interruption is None or interruption.kind != LINK)

    # the Robot interface ----------------------------------------------------------------------------
    def state(self) -> RobotState:
        busy = self._busy()
        with self._lock:
            error = describe_error(self._error_code) if self._error_code else \
                self._interruption.message if self._interruption is not None else None
            return RobotState(time=time.monotonic() - self._t0, joints=self._joints.copy(),
                              position=self._position.copy(), orientation=self._orientation.copy(),
                              gripper=self.gripper_opening, moving=busy or self._state in MOVING_STATES,
                              error=error, error_code=self._error_code)

    def sample(self) -> RobotState:
        """A fresh measurement: pose and joints read synchronously, timed when they were read."""
        t = time.monotonic()
        position, orientation = self._read_pose()
        joints = self._read_joints()
        state = self.state()
        state.time, state.position, state.orientation, state.joints = t - self._t0, position, orientation, joints
        return state

    def execute(self, trajectory: TrajectoryLike) -> Motion:
        """Time and check `trajectory` (TrajectoryRefused: nothing moves), then start it; returns at once."""
        path = as_path(trajectory)
        return self._execute(path, *self._start_pose())

    def commanded_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the next motion starts: the pose last commanded (the measured one before any)."""
        with self._lock:
            commanded = self.commanded
        return commanded if commanded is not None else super().commanded_pose()

    def _execute(self, path: TcpTrajectory, start: tuple[np.ndarray, np.ndarray], joints: np.ndarray) -> Motion:
        """`execute` of a path, the arm at `start` with `joints` (read by `_start_pose`): timed at the servo
        period (`time_path`, the strategy sends what it returns), checked by the strategy, started."""
        if not self.limits.within_start_tolerance((path.position[0], path.orientation[0]), start):
            gap, turn = pose_gap((path.position[0], path.orientation[0]), start)
            raise TrajectoryRefused(f"the trajectory starts {gap * 1000:.1f} mm and {np.degrees(turn):.1f} deg from "
                                    "the TCP; move_to its first pose before executing it")
        timed = time_path(path, self.limits, self.dt, q_start=joints)
        plan = self._strategy.prepare(timed, joints)
        motion = Motion(duration=timed.duration)
        self.cancelled.clear()
        self._motion = motion
        self._thread = threading.Thread(target=self._run, args=(motion, plan), name="xarm-motion", daemon=True)
        self._thread.start()
        return self._tell(motion, timed.position, timed.orientation, timed.t)

    def _start_pose(self) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
        """Where a new motion starts: the pose the last motion commanded once the arm has settled on it,
        confirmed by a fresh read; and the arm's joints."""
        self.check_running()   # an interruption first: the motion thread may still be holding the arm for it
        if self._busy():
            raise RobotError("the arm is moving: wait for the motion to finish or stop() it first")
        self._read_health()
        self.check_running()
        if not self._armed:
            raise RobotError("the xArm is not armed (it was in error at connect): recover() arms it")
        with self._lock:
            age = time.monotonic() - self._report_time
        if age > REPORT_MAX_AGE:
            raise RobotError(f"no state report from the xArm for {age:.2f} s (report socket down?): not moving")
        reference = self.commanded
        deadline = time.monotonic() + SETTLE_S
        while True:
            measured = self._read_pose()
            if self.limits.within_start_tolerance(measured, reference):
                break
            gap, turn = pose_gap(measured, reference)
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
        path = plan_move(start, goal, self.limits, speed, acc, dt=self.dt)
        return self._execute(replace(path, fit=Fit(speed, acc)), start, joints)

    def stop(self) -> None:
        """Cancel the current motion (its status becomes "stopped") and decelerate to rest in the background;
        returns at once, `state().moving` stays true until the arm rests."""
        self.cancelled.set()
        if self._motion is not None:
            self.finish(self._motion, "stopped")

    def gripper(self, position: float) -> Motion:
        """Command the gripper without waiting for the arm; the Motion is done on arrival or on a grasp."""
        position = float(position)
        if not gripper.in_range(position):
            raise TrajectoryRefused(f"gripper position {position} outside {gripper.RANGE}")
        self.check_running()
        return self.gripper_worker.command(position)

    def free_drive(self, enabled: bool) -> None:
        """Joint teaching mode (mode 2: the person guides the arm) on or off; the arm must be at rest."""
        if enabled and self._busy():
            raise RobotError("cannot enter free drive while the arm is moving: stop it first")
        self.check_running()
        with self.own_change():
            if enabled:  # through mode 0: from another mode set_mode(2) can end in mode 0 (xArm-Python-SDK #141)
                self._switch(Mode.POSITION)
                self._free_drive = True
                self._switch(Mode.TEACH)
                return
            self._switch(self._strategy.mode)
            with self._lock:
                self._free_drive = False
                self.commanded = (self._position.copy(), self._orientation.copy())
                self._targets = deque([self.commanded[0]], maxlen=RECENT_TARGETS)

    def recover(self) -> None:
        """The operator's re-arm: clear a controller error or an interruption and make the arm ready
        (clean_error, then configure and enable it as at connect). The measured pose is sent first as the
        latest servo target of a paused arm, so that re-arming it moves nothing."""
        self._preempt()
        api = self._api
        self._check(api.clean_error(), "clean_error")
        if api.warn_code:
            api.clean_warn()
        self._read_health()
        if self._error_code:
            raise controller_error(self._error_code, "recovery failed")
        code, state = api.get_state()
        with self._lock:
            self._state = int(state) if code == 0 else self._state
            self._interruption = None
        if self._state == State.PAUSED and api.mode == Mode.SERVO:
            self.hold_here()
        self._arm()

    def hold_here(self) -> None:
        """Send the measured pose as the latest servo target (mode 1): a paused arm resumed by anyone then
        stays where it is."""
        position, orientation = self._read_pose()
        self._servo_pose(to_sdk_poses(position, orientation)[0])
        with self._lock:
            self.commanded = (position, orientation)

    def send_servo(self, pose_sdk: np.ndarray, position: np.ndarray, orientation: np.ndarray) -> None:
        """One servo target (SDK units) for the TCP pose (position, orientation): sent, then recorded as
        commanded and as a target the reports are judged against. Refused (the error or `Interrupted`)
        once the arm stopped obeying: a paused controller keeps every target and goes to the latest when
        resumed, so nothing but `hold_here` may reach it then, not even a brake."""
        self.check_running()
        self._servo_pose(pose_sdk)
        with self._lock:
            self.commanded = (position, orientation)
            if self._targets is not None:
                self._targets.append(position)

    def _servo_pose(self, pose_sdk: np.ndarray) -> None:
        ret = self._api.set_servo_cartesian([float(v) for v in pose_sdk], speed=0, mvacc=0, mvtime=0,
                                            is_radian=False)
        self.slot.set()
        self._check(ret, "set_servo_cartesian")

    def close(self) -> None:
        """Stop the arm (decelerating), wait for it to rest, take it out of free drive (the controller is
        never left in teaching mode by a process that ends: it holds where it is), release the callbacks and
        disconnect."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            if self._api.connected:
                self._preempt()
                if self._free_drive:
                    try:
                        self.free_drive(False)
                    except RobotError as exc:
                        log.warning("the xArm at %s may still be in free drive (teaching mode): %s", self.ip, exc)
        finally:
            self._closing.set()
            self.gripper_worker.close()
            self._api.release_report_callback(self._on_report)
            self._api.disconnect()

    # motions ----------------------------------------------------------------------------------------
    def _busy(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def finish(self, motion: Motion, status: str, error: str | None = None) -> None:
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

    def _run(self, motion: Motion, plan) -> None:
        try:
            self._strategy.run(motion, plan)
            self.finish(motion, "done")
        except Interrupted as exc:
            self.finish(motion, "interrupted", str(exc))
        except Exception as exc:  # noqa: BLE001 - any failure must end the motion visibly and stop the arm
            if isinstance(exc, RobotError):
                log.warning("xArm motion ended: %s", exc)
                self.finish(motion, "error", str(exc))
            else:
                log.exception("xArm motion failed")
                self.finish(motion, "error", f"xArm motion failed: {exc}")
        finally:
            self.streaming = False

    def wait_still(self, timeout: float, still_m: float = 5e-5, reports: int = 3) -> bool:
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

    def reported(self) -> tuple[int, int, int]:
        """The latest report's (count, state, cmdnum)."""
        with self._lock:
            return self._reports, self._state, self._cmdnum

    def queued(self) -> int:
        """Commands in the controller's cache, asked synchronously (a report may predate the last sends)."""
        code, cmdnum = self._api.get_cmdnum()
        if code:
            raise RobotError(f"the xArm did not say how many commands it holds (SDK code {code})", code=code)
        with self._lock:
            self._cmdnum = int(cmdnum)
        return int(cmdnum)
