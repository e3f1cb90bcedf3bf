"""The emulated xArm controller: registers in, state machine, motion out to an arm model.

`Controller.handle(request, now)` answers one command-socket request (`wire.Request`) as the controller
does for the registers xarm-python-sdk uses; `Controller.control(now, dt)` runs once per control period
(the arm model's thread) and returns the joint command. The behaviour the driver depends on:

- states 1 moving, 2 ready, 3 paused, 4 stopped, 5 mode change, 6 decelerating; modes 0 position,
  1 servo, 2 joint teaching. `set_mode` takes effect at `set_state(0)` (state 5 until then, the command
  cache is cleared); `set_state(0)` is refused (state stays 4) while an error is set or a motor is off.
- `clean_error` clears the error but leaves the arm stopped: `motion_enable` and `set_state(0)` again.
- errors: C23 when no joint solution is within the joint limits, C35 when a target leaves the reduced TCP
  boundary with fence mode on, C60 when a servo target implies a TCP speed above 1.2 times the linear
  speed limit (the reduced one in reduced mode), measured from the command arrival times. Any error
  stops the arm with the controller's brake and clears the command cache.
- the command cache (mode 0) keeps running when the client goes away: nothing but `set_state(3/4)`,
  an error or a controller restart stops it.
- the gripper on the tool RS-485 (register 124, Modbus RTU to slave 8): enable, mode, speed, target and
  current position, error code and reset; each transaction costs `modbus_latency` seconds.
Every reply's status byte carries the error, warning and not-ready flags.
"""

from __future__ import annotations

import logging
import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ... import gripper, kinematics
from ...robot import TrajectoryRefused
from ..sdk import Mode, State
from . import wire
from .motion import Brake, Hold, LinearMove, LinearMoves, Pose, ServoMotion

log = logging.getLogger("drivers.xarm.emulator")

C_JOINT_LIMIT, C_COLLISION, C_BOUNDARY, C_SERVO_SPEED = 23, 31, 35, 60
W_CACHE_FULL = 11
CACHE_SIZE = 1024               # the controller's command cache (the SDK stops sending at 512)
MAX_LINEAR_SPEED = 1.0          # m/s: the linear speed limit outside reduced mode
C60_FACTOR = 1.2
SERVO_PERIOD_RANGE = (0.004, 0.010)   # s: the arrival interval a servo step is divided by, clamped
SERVO_IDLE_S = 0.05             # servo mode counts as moving this long after a target changed
VERSION = "6,6,XF1300000001,AC1300000001,v2.6.0"   # shorter than 40 bytes: the SDK cuts at the first NUL
ROBOT_SN, BOX_SN = "XF1300000001", "AC1300000001"
GRIPPER_SLAVE, RS485_HOST = 8, 9
GRIPPER_BAUD_INDEX = 11         # 2 000 000 baud, the SDK's default for the xArm gripper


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


@dataclass
class Gripper:
    """The xArm gripper's Modbus registers."""

    enabled: bool = False
    mode: int = 0
    speed: int = 0
    target: int = int(gripper.OPEN)
    error: int = 0


class Controller:
    """The controller over `arm`, an object with `measured() -> (q (6,), position (3,), quat (4,))`,
    `gripper_position() -> units`, `command_gripper(units)`."""

    def __init__(self, arm, modbus_latency: float = 0.004, sleep: Callable[[float], None] | None = None):
        import time

        self.arm = arm
        self.modbus_latency = modbus_latency
        self._sleep = sleep or time.sleep
        self.lock = threading.RLock()
        self.unknown_registers: set[int] = set()
        self.servo_commands: list[tuple[float, np.ndarray]] = []   # (arrival time, target mm) for measurements
        self.record_servo = False
        self.handlers = _HANDLERS      # register -> handler(controller, payload, now); tests may spy on one
        self._now, self._dt = 0.0, 0.01   # the latest time seen and control period (a brake starts from them)
        self.reset()

    # -- state --------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Power-on state: motors off, stopped, mode 0, no error, factory settings."""
        with self.lock:
            q, position, quat = self.arm.measured()
            self.settings = Settings()
            self.gripper = Gripper(target=int(round(self.arm.gripper_position())))
            self.state, self.mode, self.pending_mode = State.STOPPED, Mode.POSITION, Mode.POSITION
            self.error_code = self.warn_code = 0
            self.enabled = False
            self.pose = Pose.at_rest(position, Rotation.from_quat(quat))
            self.q_cmd = np.asarray(q, float).copy()
            self.moves = LinearMoves()
            self._new_servo()
            self.motion = Hold()

    def _new_servo(self) -> None:
        """Forget servo targets: the next one is measured against the commanded pose."""
        self.servo = ServoMotion()
        self._last_servo: tuple[float, np.ndarray] | None = None

    def raise_error(self, code: int) -> None:
        """The controller detects error `code`: it stops the arm and drops the cache."""
        with self.lock:
            if self.error_code == 0:
                log.info("controller error C%d", code)
            self.error_code = code
            self._halt(State.STOPPED)

    def set_gripper_fault(self, code: int) -> None:
        with self.lock:
            self.gripper.error = code
            self.gripper.enabled = False
            self.gripper.target = int(round(self.arm.gripper_position()))   # the fingers stop where they are

    def _halt(self, state: int) -> None:
        self.moves.clear()
        self._new_servo()
        self.motion = Brake(self.pose, self._now, self._dt)
        self.state = state

    @property
    def ready(self) -> bool:
        return self.enabled and self.error_code == 0 and self.state not in (State.STOPPED, State.MODE_CHANGE)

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
            q, position, quat = self.arm.measured()
            rpy = Rotation.from_quat(quat).as_euler("xyz")
            motors = 0x3F if self.enabled else 0
            return wire.Snapshot(
                state=self.state, mode=self.mode, cmdnum=len(self.moves), joints=(*q, 0.0),
                pose=(*(1000.0 * np.asarray(position)), *rpy), mtbrake=motors, mtable=motors,
                error_code=self.error_code, warn_code=self.warn_code, tcp_offset=tuple(self.settings.tcp_offset),
                tcp_load=tuple(self.settings.tcp_load), collision_sensitivity=self.settings.collision_sensitivity,
                teach_sensitivity=self.settings.teach_sensitivity)

    # -- the control period -------------------------------------------------------------------------------
    def control(self, now: float, dt: float) -> np.ndarray:
        """Advance the commanded pose by one period; returns the joint command (6,) for the arm."""
        with self.lock:
            self._now, self._dt = now, dt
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
            self.arm.command_gripper(self.gripper.target)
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
            self.q_cmd = kinematics.ik(pose.position, pose.rotation.as_quat(), self.q_cmd)
        except TrajectoryRefused:
            self.raise_error(C_JOINT_LIMIT)
            return
        self.pose = pose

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
            position, quat = kinematics.fk(self.q_cmd)
            self.pose = Pose.at_rest(position, Rotation.from_quat(quat))

    # -- commands -----------------------------------------------------------------------------------------
    def handle(self, request: wire.Request, now: float) -> bytes:
        """The reply to one request."""
        handler = self.handlers.get(request.register)
        if request.register == 124:   # the tool RS-485 bus is slow: wait outside the lock
            self._sleep(self.modbus_latency)
        with self.lock:
            self._now = now
            if handler is None:
                if request.register not in self.unknown_registers:
                    log.warning("register %d is not emulated: answered with no data", request.register)
                self.unknown_registers.add(request.register)
                data = b""
            else:
                data = handler(self, request.payload, now) or b""
            return wire.reply(request, self.status(), data)

    def _set_state(self, payload: bytes, now: float) -> None:
        target = payload[0]
        if target == State.START:
            if self.error_code or not self.enabled:
                return
            if self.state == State.MODE_CHANGE or self.mode != self.pending_mode:
                self.mode = self.pending_mode
                self.moves.clear()
                self._new_servo()
            if self.state == State.PAUSED:
                self.moves.restart()
            self.state = State.READY
        elif target == State.PAUSED and self.state == State.MOVING:
            self.motion = Brake(self.pose, now, self._dt)
            self.state = State.PAUSED
        elif target in (State.STOPPED, State.DECELERATING):
            self._halt(State.STOPPED if target == State.STOPPED else State.DECELERATING)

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
        self.state = State.MOVING
        return b"\0" * 3

    def _servo_cartesian(self, payload: bytes, now: float) -> None:
        x, y, z, roll, pitch, yaw = wire.floats(payload, 6)
        if not self.ready or self.mode != Mode.SERVO:
            return   # the SDK answers 0 for a wrong mode (it only logs a warning); nothing moves
        target = np.array([x, y, z])
        if self.record_servo:
            self.servo_commands.append((now, target))
        previous = self._last_servo
        reference = previous[1] if previous is not None else 1000.0 * self.pose.position
        interval = now - previous[0] if previous is not None else SERVO_PERIOD_RANGE[1]
        speed = np.linalg.norm(target - reference) / 1000.0 / float(np.clip(interval, *SERVO_PERIOD_RANGE))
        self._last_servo = (now, target)
        if speed > C60_FACTOR * self.linear_speed_limit:
            log.info("C60: servo step %.1f mm after %.1f ms (%.2f m/s)", np.linalg.norm(target - reference),
                     1000 * interval, speed)
            self.raise_error(C_SERVO_SPEED)
            return
        self.servo.set_target(target / 1000.0, Rotation.from_euler("xyz", [roll, pitch, yaw]), now)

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

    def _rs485(self, payload: bytes, now: float) -> bytes:
        """Modbus RTU to the gripper: [host, slave, function, address, ...]."""
        host, slave, function = payload[0], payload[1], payload[2]
        address, count = struct.unpack_from(">HH", payload, 3)
        g = self.gripper
        if slave != GRIPPER_SLAVE:
            return bytes([host, slave, function | 0x80, 0x0B])
        if function == 0x10:
            values = payload[8:8 + 2 * count]
            if address == 0x0100:
                g.enabled = bool(struct.unpack(">H", values)[0]) and g.error == 0
            elif address == 0x0101:
                g.mode = struct.unpack(">H", values)[0]
            elif address == 0x0303:
                g.speed = struct.unpack(">H", values)[0]
            elif address == 0x0700 and g.error == 0:
                g.target = int(np.clip(struct.unpack(">i", values)[0], gripper.CLOSED, gripper.OPEN))
            elif address == 0x0109:
                g.error = 0
            return bytes([host, slave, function]) + struct.pack(">HH", address, count)
        if function == 0x03:
            if address == 0x0702:
                value = struct.pack(">i", int(round(self.arm.gripper_position())))
            elif address == 0x000F:
                value = struct.pack(">H", g.error)
            else:
                value = b"\0" * (2 * count)
            return bytes([host, slave, function, len(value)]) + value
        return bytes([host, slave, function | 0x80, 0x01])

    def _tgpio_read(self, payload: bytes, now: float) -> bytes:
        address = struct.unpack_from(">H", payload, 1)[0]
        return struct.pack(">i", GRIPPER_BAUD_INDEX if address == 0x0A0B else 0)



def _setting(attribute: str, decode: Callable) -> Callable:
    """A handler that stores the decoded payload in `Settings.<attribute>`."""
    def setter(self: Controller, payload: bytes, now: float) -> None:
        setattr(self.settings, attribute, decode(payload))
    return setter


def _text(value: str) -> Callable:
    return lambda self, payload, now: value.encode().ljust(40, b"\0")


_HANDLERS: dict[int, Callable] = {
    1: _text(VERSION),
    2: _text(ROBOT_SN + "\0" + BOX_SN),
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
    35: _setting("tcp_offset", lambda p: wire.floats(p, 6)),
    36: _setting("tcp_load", lambda p: wire.floats(p, 4)),
    37: _setting("collision_sensitivity", lambda p: p[0]),
    38: _setting("teach_sensitivity", lambda p: p[0]),
    41: Controller._get_pose,
    42: Controller._get_joints,
    47: _setting("reduced_speed", lambda p: wire.floats(p, 1)[0]),
    48: _setting("reduced_joint_speed", lambda p: wire.floats(p, 1)[0]),
    49: lambda self, payload, now: bytes([int(self.settings.reduced_mode)]),
    50: _setting("reduced_mode", lambda p: bool(p[0])),
    52: _setting("boundary", lambda p: list(struct.unpack("<6i", p[:24]))),
    53: Controller._get_reduced_states,
    59: _setting("fence", lambda p: bool(p[0])),
    60: _setting("collision_rebound", lambda p: bool(p[0])),
    124: Controller._rs485,
    127: lambda self, payload, now: None,
    128: Controller._tgpio_read,
    253: lambda self, payload, now: None,   # feedback check: no feedback frames (the SDK then polls the state)
    254: lambda self, payload, now: None,
}
