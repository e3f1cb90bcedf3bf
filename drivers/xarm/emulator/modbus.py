"""The xArm Gripper behind the controller's tool RS-485 (register 124: Modbus RTU to slave 8).

The registers xarm-python-sdk uses (`xarm/x3/gripper.py`, `xarm/core/wrapper/uxbus_cmd.py`): enable
0x0100, mode 0x0101, speed 0x0303, target 0x0700, position 0x0702, error 0x000F, error reset 0x0109,
status 0x0000 and the firmware version 0x0801-0x0803. Behaviour:

- the status register's low bits: 0 stopped, 1 moving, 2 grasping (the `get_gripper_status` docstring,
  `xarm/wrapper/xarm_api.py`, "only available if gripper_version >= 3.4.3", so the version reads 3.4.3);
  here "moving" means the fingers moved, or got a target, within the last STILL_S, and "grasping" that
  they stand still short of the target;
- a target sent to a gripper that is not enabled is discarded and a disabled gripper's fingers are held
  where they are: an assumption (no vendor statement; the SDK's `set_gripper_position(auto_enable=True)`
  enabling first suggests it); enabling again holds them there until a new target;
- a fault (the error register set) disables the gripper; the SDK then answers 102 (`gripper.py`);
- `stuck` (a motor that no longer turns): the fingers hold their opening, targets are accepted, no error.
"""

from __future__ import annotations

import struct

import numpy as np

from ... import gripper as units

GRIPPER_SLAVE = 8
FIRMWARE = (3, 4, 3)
STOPPED, MOVING, GRASPING = 0, 1, 2
STILL_S = 0.05            # s: the fingers count as moving until still this long (an assumption)
STILL_SPEED = 20.0        # units/s: slower than this is still (2 mm/s of finger gap)
ARRIVED = 5.0             # units: this close to the target is arrived, not grasping (an assumption)
_ILLEGAL_FUNCTION, _NO_RESPONSE = 0x01, 0x0B


class XArmGripper:
    """The gripper's registers and its fingers, at `opening` (vendor units) at power-on."""

    def __init__(self, opening: float):
        self.enabled = False
        self.mode = self.speed = self.error = 0
        self.target = int(round(opening))
        self.stuck = False
        self._opening = float(opening)
        self._hold: float | None = float(opening)   # where undriven fingers stay (None: driven)
        self._moved = -np.inf        # when the fingers last moved or got a target

    @property
    def driven(self) -> bool:
        return self.enabled and not self.stuck

    def fault(self, code: int) -> None:
        """The gripper reports error `code` and stops where it is."""
        self.error = code
        self._disable()

    def _disable(self) -> None:
        self.enabled = False
        self.target = int(round(self._opening))

    def command(self, opening: float, now: float, dt: float) -> float:
        """One control period: the measured finger opening in, the opening to hold or drive to out."""
        if abs(opening - self._opening) > STILL_SPEED * dt:
            self._moved = now
        self._opening = opening
        if not self.driven:
            if self._hold is None:   # they stop where they are now, not where the last period began
                self._hold = opening
            return self._hold
        self._hold = None
        return float(self.target)

    def status(self, now: float) -> int:
        if now - self._moved < STILL_S:
            return MOVING
        return STOPPED if abs(self._opening - self.target) <= ARRIVED else GRASPING

    # -- Modbus RTU ---------------------------------------------------------------------------------------
    def request(self, payload: bytes, now: float) -> bytes:
        """The reply to [host, slave, function, address u16, count u16, ...]."""
        host, slave, function = payload[0], payload[1], payload[2]
        address, count = struct.unpack_from(">HH", payload, 3)
        if slave != GRIPPER_SLAVE:
            return bytes([host, slave, function | 0x80, _NO_RESPONSE])
        if function == 0x10:
            self._write(address, payload[8:8 + 2 * count], now)
            return bytes([host, slave, function]) + struct.pack(">HH", address, count)
        if function == 0x03:
            value = self._read(address, now) or b"\0" * (2 * count)
            return bytes([host, slave, function, len(value)]) + value
        return bytes([host, slave, function | 0x80, _ILLEGAL_FUNCTION])

    def _write(self, address: int, values: bytes, now: float) -> None:
        if address == 0x0100:
            if struct.unpack(">H", values)[0] and self.error == 0:
                self.enabled = True
            else:
                self._disable()
        elif address == 0x0101:
            self.mode = struct.unpack(">H", values)[0]
        elif address == 0x0303:
            self.speed = struct.unpack(">H", values)[0]
        elif address == 0x0700 and self.enabled:
            self.target = int(np.clip(struct.unpack(">i", values)[0], units.CLOSED, units.OPEN))
            self._moved = now
        elif address == 0x0109:
            self.error = 0

    def _read(self, address: int, now: float) -> bytes | None:
        if address == 0x0702:
            return struct.pack(">i", int(round(self._opening)))
        if address == 0x000F:
            return struct.pack(">H", self.error)
        if address == 0x0000:
            return struct.pack(">H", self.status(now))
        if 0x0801 <= address <= 0x0803:
            return struct.pack(">H", FIRMWARE[address - 0x0801])
        return None
