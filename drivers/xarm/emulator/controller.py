"""The emulated xArm controller: registers in, state machine, motion out to an arm model.

`Controller.handle(request, now)` answers one command-socket request (`wire.Request`) as the controller
does for the registers xarm-python-sdk uses; `Controller.control(now, dt)` runs once per control period
(the arm model's thread) and returns the joint command. Sources: the xArm User Manual V2.0.0 p.187
("manual"), xArm-Python-SDK issues (SDK#N), xarm_ros(2) issues, and the SDK 1.18.4 source.

States (manual): 1 moving, 2 ready, 3 paused, 4 stopped (power-on), 5 system reset, 6 decelerating;
modes 0 position, 1 servo, 2 joint teaching.
- `set_state(0)` starts the pending mode; refused (state stays) while an error is set or a motor is off.
- pause, `set_state(3)` from 1 or 2: the arm brakes and holds; the mode-0 cache is kept and
  `set_state(0)` resumes the interrupted move from where the arm stopped (manual: "resume the motion at
  the interruption"; SDK#80: a pause keeps the mode and the queue). In mode 1 servo targets are still
  taken while paused, the newest wins and nothing moves; `set_state(0)` goes to it at once, in one
  control period (SDK#80: "will immediately respond to the latest received command"). A move sent while
  paused is cached and the arm stays paused (an assumption; manual, state 3: "the motion commands buffer
  may not be empty"). A pause asked in 4, 5 or 6 is ignored (no source: the arm is already stopping or
  stopped and still needs `set_state(0)`).
- stop, `set_state(4)` (or 6: decelerating, then 4): brake, drop the cache and the servo target, mode 0
  (manual: "terminates the current motion and clears the cached subsequent commands"; SDK#80's reporter:
  a stop "takes the robot out of servoJ mode and into position mode"; 6 the same: no source). Motion
  commands in 4, 5 and 6 are discarded (manual: "Otherwise the commands sent will be discarded").
- `set_mode` brakes, clears the cache, state 5 until `set_state(0)` (manual: state 5 "after the mode
  switch").
- configuration resets: writes of the TCP offset (register 35), the payload (36) and the collision
  sensitivity (37) are stored at once and reset the system `reset_delay` s later: brake, cache and servo
  target cleared, mode 0, state 5 (state 4 stays 4) (SDK#107: "clearing command buffer, going to mode 0
  and setting state to 5 ... some reaction time"; xarm_ros#46; manual, state 5). The new offset and
  payload take effect at the reset; `reset_delay` (0.05 s) is an assumption. The payload is a motion
  command to the SDK (`xarm/x3/base.py: set_tcp_load`, `xarm_is_ready` and `_check_code(...,
  is_move_cmd=True)`): not ready, it is discarded as motion commands are.
- the reported pose (register 41, every report) is the flange (forward kinematics of the measured
  joints) composed with the TCP offset (`frames.Tool`); targets (servo, queued, the boundary check) are
  TCP poses under the offset in effect. The power-on offset and payload stand for the controller's
  saved configuration (a controller after `clean_conf`: zeros); what the SDK sets is lost at a restart
  (the `set_tcp_offset` docstring, `xarm/wrapper/xarm_api.py`: "If not saved, it will be lost after
  reboot").
- errors, each braking the arm with the controller's brake and dropping the cache (state 4; the mode is
  kept: no source says an error changes it): C23 when a target needs a joint beyond the limits of the
  serial number's table (`xarm/core/config/x_config.py` XARM6_X4 / XARM6_X4_1305, the switch in
  `xarm/x3/xarm.py: _is_out_of_joint_range`), C35 when a target leaves the reduced TCP boundary with
  fence mode on, C60 when a servo target implies a TCP speed above C60_FACTOR (1.2, an assumption) times
  the linear speed limit (the reduced one in reduced mode), C24 in reduced mode when it implies a joint
  speed above the reduced max joint speed (register 48, rad/s; C24_FACTOR 1.0: none is documented)
  (`xarm/core/config/x_code.py`: C24 "Speed Exceeds Limit", C60 "Linear speed exceeded limit in servo_j
  mode"); in reduced mode the reduced joint range (register 58) narrows the joint limits (the
  `set_reduced_joint_range` docstring: it takes effect with the reduced mode); C22 with self-collision
  detection on (register 77) and the xArm Gripper as the tool model (register 78, model 1), when the
  commanded joints put two parts of the arm and gripper in contact (the arm's own MJCF geometry,
  `drivers.collision`, no clearance; the `set_self_collision_detection` docstring); C60's speeds for
  `get_c60_error_info` (register 234, info 105).
- servo targets are judged as they arrive, from real arrival times: against the newest target of an
  earlier 4 ms receive cycle (xarm_ros2#89; the controller executes the newest of a cycle: "execute only
  the last instruction", the `set_servo_cartesian` docstring), over the time between the two arrivals,
  at least one cycle; the first target after a start against the commanded pose over one control period
  (an assumption). Two commands in one cycle are a recorded violation (`servo_violations`), no error
  (xarm_ros2#89 documents none).
- the command cache (mode 0) keeps running when the client goes away: nothing but a pause, a stop, an
  error, a reset or a controller restart stops it.
- the gripper on the tool RS-485 (`modbus.XArmGripper`); each transaction costs `modbus_latency` s.
- the serial number (register 2 and the version string) is settable.
Every reply's status byte carries the error, warning and not-ready flags; a request too short for its
register, holding a NaN or an infinity, or whose frame declares an impossible length is answered with
the invalid bit (0x08: the SDK's code 10), and changes nothing.

Not emulated: the controller's own IK and planner (the project's kinematics stand in), self-collision
with tool models other than the xArm Gripper, joint speed outside reduced mode, the payload's centre of mass (stored, not used), whether the
controller queues a payload write behind the cached moves (here it resets at once), when a new offset
applies on a real controller (here at its reset, the old one until then), feedback frames, `save_conf`.
"""

from __future__ import annotations

import logging
import struct
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ... import collision, gripper, kinematics
from ...robot import TrajectoryRefused
from ..arm_model import joint_ranges
from ..sdk import Mode, State
from . import wire
from .frames import Tool
from .modbus import XArmGripper
from .motion import Brake, Hold, LinearMove, LinearMoves, Pose, ServoMotion

log = logging.getLogger("drivers.xarm.emulator")

C_JOINT_LIMIT, C_JOINT_SPEED, C_COLLISION, C_BOUNDARY, C_SERVO_SPEED = 23, 24, 31, 35, 60
W_CACHE_FULL = 11
CACHE_SIZE = 1024               # the controller's command cache (the SDK stops sending at 512)
MAX_LINEAR_SPEED = 1.0          # m/s: the linear speed limit outside reduced mode
C60_FACTOR = 1.2
C24_FACTOR = 1.0                # joint speed limit factor: none documented
RECEIVE_CYCLE = 0.004           # s: the controller reads servo commands once per cycle (xarm_ros2#89)
SERVO_IDLE_S = 0.05             # servo mode counts as moving this long after a target changed
RESET_DELAY = 0.05              # s: a configuration write to its system reset (SDK#107 "some reaction time")
DEFAULT_SERIAL, BOX_SN, FIRMWARE = "XF1300000001", "AC1300000001", "v2.6.0"
GRIPPER_BAUD_INDEX = 11         # 2 000 000 baud, the SDK's default for the xArm gripper
_STOPPED_STATES = (State.STOPPED, State.MODE_CHANGE, State.DECELERATING)
C_SELF_COLLISION = 22
TOOL_XARM_GRIPPER = 1           # `set_collision_tool_model(1)`: the xArm Gripper, the cell's tool
C60_INFO = 105                  # `get_common_info(105)`: [linear speed limit, the speed that tripped C60] mm/s

def _numbers(values, count: int, what: str) -> list[float]:
    """`values` as `count` floats (None: zeros)."""
    values = [0.0] * count if values is None else [float(v) for v in values]
    if len(values) != count:
        raise ValueError(f"{what}: expected {count} numbers, got {len(values)}")
    return values


def _checked_serial(serial: str) -> str:
    if not (isinstance(serial, str) and serial[2:6].isdigit() and len(serial) <= 16 and serial.isalnum()):
        raise ValueError(f"xArm serial number {serial!r}: expected up to 16 letters and digits, digits 3-6 "
                         "numeric (e.g. XF1305000001)")
    return serial


@dataclass
class Settings:
    """What the SDK configures and the controller keeps (until a restart)."""

    tcp_offset: list = field(default_factory=lambda: [0.0] * 6)     # mm, rad
    tcp_load: list = field(default_factory=lambda: [0.0] * 4)       # kg, mm
    boundary: list = field(default_factory=lambda: [0.0] * 6)       # x max, x min, y max, y min, z max, z min (mm)
    reduced_speed: float = 250.0                                     # mm/s
    reduced_joint_speed: float = 1.0                                 # rad/s
    reduced_mode: bool = False
    fence: bool = False
    collision_rebound: bool = False
    collision_sensitivity: int = 3
    teach_sensitivity: int = 3
    reduced_joint_range: list | None = None                         # rad, [min, max] per joint (14 numbers)
    self_collision: bool = False
    collision_tool: int = 0                                          # the end effector's model for C22


@dataclass(frozen=True)
class ServoArrival:
    """A servo target as the controller received it: arrival time, receive cycle, position (m) and its
    joints (None when not solved)."""

    time: float
    cycle: int
    position: np.ndarray
    q: np.ndarray | None


class Controller:
    """The controller over `arm`, an object with `measured() -> (q (6,), ...)`, `gripper_position() ->
    units`, `command_gripper(units)` and `set_payload(kg)`. `tcp_offset` (mm, rad) and `tcp_load` (kg, mm)
    are the saved configuration a power-on starts from."""

    def __init__(self, arm, modbus_latency: float = 0.004, sleep: Callable[[float], None] | None = None, *,
                 reset_delay: float = RESET_DELAY, tcp_offset=None, tcp_load=None, serial: str = DEFAULT_SERIAL):
        import time

        self.arm = arm
        self.modbus_latency = modbus_latency
        self.reset_delay = reset_delay
        self.serial = _checked_serial(serial)
        self.joint_limits = np.array(joint_ranges(serial))
        self._saved = Settings(tcp_offset=_numbers(tcp_offset, 6, "tcp_offset"),
                               tcp_load=_numbers(tcp_load, 4, "tcp_load"))
        self._sleep = sleep or time.sleep
        self.lock = threading.RLock()
        self.unknown_registers: set[int] = set()
        self.servo_commands: list[tuple[float, np.ndarray]] = []   # (arrival time, target mm) for measurements
        self.record_servo = False
        self.servo_violations: list[float] = []   # arrival times of servo commands a second in their cycle
        self.handlers = _HANDLERS      # register -> handler(controller, payload, now); tests may spy on one
        self._checker = collision.CollisionChecker(margin=0.0, table=False)
        self._c60_info = (0.0, 0.0)    # mm/s: the limit and the speed of the last C60
        self._now, self._dt = 0.0, 0.01   # the latest time seen and control period (a brake starts from them)
        self.reset()

    @property
    def version(self) -> str:
        return f"6,6,{self.serial},{BOX_SN},{FIRMWARE}"   # under 40 bytes: the SDK cuts at the first NUL

    # -- state --------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Power-on: motors off, stopped, mode 0, no error, the saved configuration."""
        with self.lock:
            q, _, _ = self.arm.measured()
            self.settings = Settings(tcp_offset=list(self._saved.tcp_offset), tcp_load=list(self._saved.tcp_load))
            self.gripper = XArmGripper(self.arm.gripper_position())
            self.state, self.mode, self.pending_mode = State.STOPPED, Mode.POSITION, Mode.POSITION
            self.error_code = self.warn_code = 0
            self.enabled = False
            self._resets: deque[float] = deque()
            self._solved: tuple[tuple[bytes, bytes], np.ndarray] | None = None
            self.q_cmd = np.asarray(q, float).copy()
            self.tool = Tool.from_offset(self.settings.tcp_offset)
            self.pose = Pose.at_rest(*self.tool.tcp(self.q_cmd))
            self._apply_settings()
            self.moves = LinearMoves()
            self._new_servo()
            self.motion = Hold()

    def _new_servo(self) -> None:
        """Forget servo targets: the next one is measured against the commanded pose."""
        self.servo = ServoMotion()
        self._servo_last: ServoArrival | None = None    # the newest target
        self._servo_ref: ServoArrival | None = None     # the newest of an earlier receive cycle

    def _apply_settings(self) -> None:
        """The stored TCP offset and payload take effect: the commanded pose is the new TCP's."""
        tool = Tool.from_offset(self.settings.tcp_offset)
        self.pose, self.tool = tool.reexpress(self.pose, self.tool), tool
        self.arm.set_payload(self.settings.tcp_load[0])

    def raise_error(self, code: int) -> None:
        """The controller detects error `code`: it stops the arm and drops the cache (the mode stays)."""
        with self.lock:
            if self.error_code == 0:
                log.info("controller error C%d", code)
            self.error_code = code
            self._halt(State.STOPPED)

    def set_gripper_fault(self, code: int) -> None:
        with self.lock:
            self.gripper.fault(code)

    def _halt(self, state: int) -> None:
        self.moves.clear()
        self._new_servo()
        self.motion = Brake(self.pose, self._now, self._dt)
        self.state = state

    def _stop(self, state: int) -> None:
        """`set_state(4)` (or 6): halt, and back to mode 0 (SDK#80)."""
        self._halt(state)
        self.mode = self.pending_mode = Mode.POSITION

    def _system_reset(self) -> None:
        """A configuration change lands (SDK#107): halt in state 5 (4 stays 4), mode 0, new offset and payload."""
        log.info("system reset after a configuration change")
        self._apply_settings()
        self.mode = self.pending_mode = Mode.POSITION
        self._halt(State.STOPPED if self.state == State.STOPPED else State.MODE_CHANGE)

    def _advance(self, now: float) -> None:
        """Run the system resets that are due."""
        while self._resets and self._resets[0] <= now:
            self._resets.popleft()
            self._system_reset()

    @property
    def ready(self) -> bool:
        return self.enabled and self.error_code == 0 and self.state not in _STOPPED_STATES

    def status(self) -> int:
        flags = 0
        if self.error_code:
            flags |= wire.STATUS_ERROR
        if self.warn_code:
            flags |= wire.STATUS_WARN
        if not self.ready:
            flags |= wire.STATUS_NOT_READY
        return flags

    def snapshot(self) -> wire.Snapshot:
        with self.lock:
            q, _, _ = self.arm.measured()
            position, rotation = self.tool.tcp(q)
            motors = 0x3F if self.enabled else 0
            return wire.Snapshot(
                state=self.state, mode=self.mode, cmdnum=len(self.moves), joints=(*q, 0.0),
                pose=(*(1000.0 * position), *rotation.as_euler("xyz")), mtbrake=motors, mtable=motors,
                error_code=self.error_code, warn_code=self.warn_code, tcp_offset=tuple(self.settings.tcp_offset),
                tcp_load=tuple(self.settings.tcp_load), collision_sensitivity=self.settings.collision_sensitivity,
                teach_sensitivity=self.settings.teach_sensitivity)

    # -- the control period -------------------------------------------------------------------------------
    def control(self, now: float, dt: float) -> np.ndarray:
        """Advance the commanded pose by one period; returns the joint command (6,) for the arm."""
        with self.lock:
            self._now, self._dt = now, dt
            self._advance(now)
            if self.state in (State.MOVING, State.READY) and self.ready:
                self.motion = self.servo if self.mode == Mode.SERVO else \
                    self.moves if self.mode == Mode.POSITION else Hold()
            pose = self.motion.step(self.pose, now, dt)
            if isinstance(self.motion, Brake) and self.motion.finished(now):
                self.motion = Hold()
                if self.state == State.DECELERATING:
                    self.state = State.STOPPED
            self._follow(pose)
            if self.state in (State.MOVING, State.READY):
                self.state = State.MOVING if self._moving(now) else State.READY
            self.arm.command_gripper(self.gripper.command(self.arm.gripper_position(), now, dt))
            return self.q_cmd.copy()

    def _moving(self, now: float) -> bool:
        if self.mode == Mode.SERVO:
            return now - self.servo.last_change < SERVO_IDLE_S
        return self.mode == Mode.POSITION and self.moves.active

    def _follow(self, pose: Pose) -> None:
        """Solve the commanded pose; a pose out of reach or out of the boundary is a controller error."""
        if np.allclose(pose.position, self.pose.position, atol=1e-9) and \
                (pose.rotation * self.pose.rotation.inv()).magnitude() < 1e-9:
            self.pose = pose
            return
        if self._outside_boundary(pose.position):
            self.raise_error(C_BOUNDARY)
            return
        try:
            q = self._solve(pose.position, pose.rotation, self.q_cmd)
        except TrajectoryRefused:
            self.raise_error(C_JOINT_LIMIT)
            return
        if self._self_collides(q):
            self.raise_error(C_SELF_COLLISION)
            return
        self.q_cmd = q
        self.pose = pose

    def _solve(self, position, rotation: Rotation, q_init) -> np.ndarray:
        """Joints putting the TCP (under the offset in effect) at `position` (m), `rotation`, within this
        serial number's joint limits; TrajectoryRefused otherwise. The last solution is kept: a servo
        target solved on arrival is not solved again when the arm goes there."""
        target = self.tool.ik_target(position, rotation)
        key = (target[0].tobytes(), target[1].tobytes())
        if self._solved is not None and self._solved[0] == key:
            return self._solved[1]
        q = kinematics.ik(*target, q_init)
        limits = self.active_joint_limits()
        if np.any(q < limits[:, 0] - 1e-9) or np.any(q > limits[:, 1] + 1e-9):
            raise TrajectoryRefused(f"joints {np.round(np.degrees(q), 1).tolist()} deg outside the limits of "
                                    f"serial {self.serial}")
        self._solved = (key, q)
        return q

    def active_joint_limits(self) -> np.ndarray:
        """(6, 2) rad: the serial number's table, within the reduced joint range in reduced mode (the
        `set_reduced_joint_range` docstring: it takes effect with `set_reduced_mode(True)`)."""
        s = self.settings
        if not (s.reduced_mode and s.reduced_joint_range):
            return self.joint_limits
        reduced = np.asarray(s.reduced_joint_range, float).reshape(7, 2)[:6]
        return np.stack([np.maximum(self.joint_limits[:, 0], reduced[:, 0]),
                         np.minimum(self.joint_limits[:, 1], reduced[:, 1])], axis=1)

    def _self_collides(self, q) -> bool:
        """With self-collision detection on and the xArm Gripper as the tool model, whether joints `q` put
        two parts of the arm and gripper in contact (the arm's own collision geometry, `drivers.collision`,
        no clearance and no table: the controller knows neither)."""
        s = self.settings
        if not (s.self_collision and s.collision_tool == TOOL_XARM_GRIPPER):
            return False
        opening = float(np.clip(self.arm.gripper_position(), gripper.CLOSED, gripper.OPEN))   # measured: may be off by a hair
        return self._checker.first_contact(np.asarray(q)[None], opening) is not None

    def _outside_boundary(self, position) -> bool:
        s = self.settings
        if not (s.fence and s.reduced_mode):
            return False
        x, y, z = 1000.0 * np.asarray(position)
        b = s.boundary
        return not (b[1] <= x <= b[0] and b[3] <= y <= b[2] and b[5] <= z <= b[4])

    def guide(self, q) -> None:
        """The person moves the arm by hand (teaching mode only): the joints follow `q`."""
        with self.lock:
            if self.mode != Mode.TEACH or not self.ready:
                raise RuntimeError("the arm can be guided by hand only in teaching mode (mode 2)")
            self.q_cmd = np.asarray(q, float).copy()
            self.pose = Pose.at_rest(*self.tool.tcp(self.q_cmd))

    # -- commands -----------------------------------------------------------------------------------------
    def handle(self, request: wire.Request, now: float) -> bytes:
        """The reply to one request."""
        handler = self.handlers.get(request.register)
        if request.register == 124:   # the tool RS-485 bus is slow: wait outside the lock
            self._sleep(self.modbus_latency)
        with self.lock:
            self._now = now
            self._advance(now)
            if request.malformed:
                return wire.reply(request, self.status() | wire.STATUS_INVALID)
            if handler is None:
                if request.register not in self.unknown_registers:
                    log.warning("register %d is not emulated: answered with no data", request.register)
                self.unknown_registers.add(request.register)
                return wire.reply(request, self.status())
            try:
                data = handler(self, request.payload, now) or b""
            except (ValueError, IndexError, struct.error) as exc:   # a payload too short, or a NaN: nothing changes
                log.info("register %d: invalid request (%s)", request.register, exc)
                return wire.reply(request, self.status() | wire.STATUS_INVALID)
            return wire.reply(request, self.status(), data)

    def _set_state(self, payload: bytes, now: float) -> None:
        target = payload[0]
        if target == State.START:
            self._start()
        elif target == State.PAUSED and self.state in (State.MOVING, State.READY):
            self.motion = Brake(self.pose, now, self._dt)
            self.state = State.PAUSED
        elif target in (State.STOPPED, State.DECELERATING):
            self._stop(target)

    def _start(self) -> None:
        if self.error_code or not self.enabled:
            return
        if self.state == State.MODE_CHANGE or self.mode != self.pending_mode:
            self.mode = self.pending_mode
            self.moves.clear()
            self._new_servo()
        if self.state == State.PAUSED:
            self.moves.restart()
        self.state = State.READY

    def _set_mode(self, payload: bytes, now: float) -> None:
        self.pending_mode = payload[0]
        self.moves.clear()
        self._new_servo()
        if self.state != State.STOPPED:
            self.motion = Brake(self.pose, now, self._dt)
            self.state = State.MODE_CHANGE

    def _motion_enable(self, payload: bytes, now: float) -> None:
        enable = bool(payload[1])
        if not enable and self.enabled:
            self._halt(State.STOPPED)
        self.enabled = enable
        if enable and self.state not in (State.STOPPED, State.MODE_CHANGE):
            self.state = State.STOPPED

    def _clean_error(self, payload: bytes, now: float) -> None:
        self.error_code = 0

    def _clean_warn(self, payload: bytes, now: float) -> None:
        self.warn_code = 0

    def _move_line(self, payload: bytes, now: float) -> bytes:
        values = wire.floats(payload, 10 if len(payload) >= 40 else 9)
        if not self.ready or self.mode != Mode.POSITION:
            return b"\0" * 3
        if len(self.moves) >= CACHE_SIZE:
            self.warn_code = W_CACHE_FULL
            return b"\0" * 3
        x, y, z, roll, pitch, yaw, speed, acc = values[:8]
        radius = values[9] if len(values) >= 10 else -1.0
        position = np.array([x, y, z]) / 1000.0
        if self._outside_boundary(position):
            self.raise_error(C_BOUNDARY)
            return b"\0" * 3
        limit = self.settings.reduced_speed if self.settings.reduced_mode else 1000.0 * MAX_LINEAR_SPEED
        self.moves.push(LinearMove(position, Rotation.from_euler("xyz", [roll, pitch, yaw]),
                                   speed=min(max(speed, 0.1), limit) / 1000.0, acc=max(acc, 1.0) / 1000.0,
                                   radius=radius / 1000.0 if radius >= 0 else -1.0))
        if self.state == State.READY:
            self.state = State.MOVING
        return b"\0" * 3

    def _servo_cartesian(self, payload: bytes, now: float) -> None:
        x, y, z, roll, pitch, yaw = wire.floats(payload, 6)
        if not self.ready or self.mode != Mode.SERVO:
            return   # the SDK answers 0 for a wrong mode (it only logs a warning); nothing moves
        position, rotation = np.array([x, y, z]) / 1000.0, Rotation.from_euler("xyz", [roll, pitch, yaw])
        if self.record_servo:
            self.servo_commands.append((now, 1000.0 * position))
        cycle = int(now // RECEIVE_CYCLE)
        reference = self._servo_reference(now, cycle)
        q = self._servo_joints(position, rotation, reference)
        code = self._servo_speed_error(position, q, reference, now)
        if code:
            self.raise_error(code)
            return
        self.servo.set_target(position, rotation, now)
        self._servo_last = ServoArrival(now, cycle, position, q)

    def _servo_reference(self, now: float, cycle: int) -> ServoArrival:
        """What a servo target arriving now is measured against: the newest target of an earlier receive
        cycle (the controller executes the newest of each cycle), else the commanded pose one control
        period ago. A second command in one cycle is recorded in `servo_violations` (xarm_ros2#89)."""
        last = self._servo_last
        if last is not None and last.cycle == cycle:
            self.servo_violations.append(now)
            log.debug("two servo commands in one %g ms receive cycle", 1000 * RECEIVE_CYCLE)
        else:
            self._servo_ref = last
        return self._servo_ref or ServoArrival(now - self._dt, cycle - 1, self.pose.position, self.q_cmd)

    def _servo_joints(self, position, rotation: Rotation, reference: ServoArrival) -> np.ndarray | None:
        """The joints of a servo target, solved on arrival in reduced mode only (for C24); None when
        not needed or not solvable (C23 follows when the arm gets there)."""
        if not self.settings.reduced_mode:
            return None
        try:
            return self._solve(position, rotation, self.q_cmd if reference.q is None else reference.q)
        except TrajectoryRefused:
            return None

    def _servo_speed_error(self, position, q, reference: ServoArrival, now: float) -> int:
        """C60 or C24 for a servo target, from the real time between its arrival and the reference's
        (at least one receive cycle: the controller sees no finer), else 0."""
        interval = max(now - reference.time, RECEIVE_CYCLE)
        step = float(np.linalg.norm(position - reference.position))
        if step / interval > C60_FACTOR * self.linear_speed_limit:
            log.info("C60: servo step %.1f mm after %.1f ms (%.2f m/s)", 1000 * step, 1000 * interval, step / interval)
            self._c60_info = (1000.0 * self.linear_speed_limit, 1000.0 * step / interval)
            return C_SERVO_SPEED
        if q is not None and reference.q is not None:
            joint_speed = float(np.abs(q - reference.q).max()) / interval
            if joint_speed > C24_FACTOR * self.settings.reduced_joint_speed:
                log.info("C24: servo joint step %.2f deg after %.1f ms (%.2f rad/s)",
                         np.degrees(joint_speed * interval), 1000 * interval, joint_speed)
                return C_JOINT_SPEED
        return 0

    @property
    def linear_speed_limit(self) -> float:
        """m/s: the reduced TCP speed in reduced mode, else the arm's maximum."""
        return self.settings.reduced_speed / 1000.0 if self.settings.reduced_mode else MAX_LINEAR_SPEED

    def _get_pose(self, payload: bytes, now: float) -> bytes:
        return wire.pack_floats(self.snapshot().pose)

    def _get_joints(self, payload: bytes, now: float) -> bytes:
        return wire.pack_floats(self.snapshot().joints)

    def _get_reduced_states(self, payload: bytes, now: float) -> bytes:
        s = self.settings
        data = bytes([int(s.reduced_mode)]) + struct.pack(">6h", *(int(v) for v in s.boundary)) + \
            wire.pack_floats([s.reduced_speed, s.reduced_joint_speed])
        return data + wire.pack_floats([0.0] * 14) + bytes([int(s.fence), int(s.collision_rebound)])

    def _common_info(self, payload: bytes, now: float) -> bytes:
        """`get_common_info`: only C60's, [limit, tripping speed] mm/s (the `get_c60_error_info` docstring)."""
        return wire.pack_floats(self._c60_info) if payload[:1] == bytes([C60_INFO]) else b""

    def _tgpio_read(self, payload: bytes, now: float) -> bytes:
        address = struct.unpack_from(">H", payload, 1)[0]
        return struct.pack(">i", GRIPPER_BAUD_INDEX if address == 0x0A0B else 0)


def _setting(attribute: str, decode: Callable) -> Callable:
    """A handler that stores the decoded payload in `Settings.<attribute>`."""
    def setter(self: Controller, payload: bytes, now: float) -> None:
        setattr(self.settings, attribute, decode(payload))
    return setter


def _resetting(attribute: str, decode: Callable, motion_command: bool = False) -> Callable:
    """A `_setting` whose write resets the system `reset_delay` s later (SDK#107); a `motion_command`
    is discarded when the controller is not ready."""
    store = _setting(attribute, decode)

    def setter(self: Controller, payload: bytes, now: float) -> None:
        if motion_command and not self.ready:
            return
        store(self, payload, now)
        self._resets.append(now + self.reset_delay)
    return setter


def _text(text: Callable[[Controller], str]) -> Callable:
    return lambda self, payload, now: text(self).encode().ljust(40, b"\0")


_HANDLERS: dict[int, Callable] = {
    1: _text(lambda self: self.version),
    2: _text(lambda self: self.serial + "\0" + BOX_SN),
    11: Controller._motion_enable,
    12: Controller._set_state,
    13: lambda self, payload, now: bytes([self.state]),
    14: lambda self, payload, now: struct.pack(">H", len(self.moves)),
    15: lambda self, payload, now: bytes([self.error_code, self.warn_code]),
    16: Controller._clean_error,
    17: Controller._clean_warn,
    19: Controller._set_mode,
    21: Controller._move_line,
    30: Controller._servo_cartesian,
    35: _resetting("tcp_offset", lambda p: wire.floats(p, 6)),
    36: _resetting("tcp_load", lambda p: wire.floats(p, 4), motion_command=True),
    37: _resetting("collision_sensitivity", lambda p: p[0]),
    38: _setting("teach_sensitivity", lambda p: p[0]),
    41: Controller._get_pose,
    42: Controller._get_joints,
    47: _setting("reduced_speed", lambda p: wire.floats(p, 1)[0]),
    48: _setting("reduced_joint_speed", lambda p: wire.floats(p, 1)[0]),
    49: lambda self, payload, now: bytes([int(self.settings.reduced_mode)]),
    50: _setting("reduced_mode", lambda p: bool(p[0])),
    52: _setting("boundary", lambda p: list(struct.unpack("<6i", p[:24]))),
    53: Controller._get_reduced_states,
    58: _setting("reduced_joint_range", lambda p: wire.floats(p, 14)),
    59: _setting("fence", lambda p: bool(p[0])),
    60: _setting("collision_rebound", lambda p: bool(p[0])),
    77: _setting("self_collision", lambda p: bool(p[0])),
    78: _setting("collision_tool", lambda p: p[0]),
    124: lambda self, payload, now: self.gripper.request(payload, now),
    127: lambda self, payload, now: None,
    128: Controller._tgpio_read,
    253: lambda self, payload, now: None,   # feedback check: no feedback frames (the SDK then polls the state)
    234: Controller._common_info,
    254: lambda self, payload, now: None,
}
