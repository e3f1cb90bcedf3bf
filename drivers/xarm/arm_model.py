"""Which xArm6 is connected, and the joint ranges and speeds that arm allows.

The joint ranges depend on the arm's serial number: xarm-python-sdk (`xarm/core/config/x_config.py`,
`XCONF.Robot.JOINT_LIMITS`) has one table for xArm6 type X4 and a tighter one for arms whose serial
digits 3-6 lie from 1305 up to below 8500 (the switch is in `xarm/x3/xarm.py`, `_is_out_of_joint_range`).
The figures are copied from that table (data, not code) so that the driver checks without reaching into
the SDK's internals; a margin keeps planned paths off the controller's own limit (C23).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bt_runtime.util.errors import UserError

from ..robot import Limits

XARM6_AXES = 6
TYPE_X4 = 6                      # the xArm6 whose geometry `drivers.kinematics` models
JOINT_MARGIN = np.radians(1.0)   # planned joints stay this far inside the arm's ranges
MAX_REDUCED_JOINT_SPEED = np.pi  # rad/s: the controller's joint speed limit (180 deg/s)
REDUCED_JOINT_SPEED_MARGIN = 1.5  # the controller's reduced joint speed = this x Limits.max_joint_speed

_TWO_PI = 2 * np.pi
# XARM6_X4 and XARM6_X4_1305 of the SDK's table, rad
JOINT_RANGES_X4 = ((-_TWO_PI, _TWO_PI), (-2.059488, 2.094395), (-3.92699, 0.191986),
                   (-_TWO_PI, _TWO_PI), (-1.692969, np.pi), (-_TWO_PI, _TWO_PI))
JOINT_RANGES_X4_1305 = ((-_TWO_PI, _TWO_PI), (-2.042035, 2.024581), (-3.822271, 0.174532),
                        (-_TWO_PI, _TWO_PI), (-1.692969, np.pi), (-_TWO_PI, _TWO_PI))


def joint_ranges(serial: str | None) -> tuple[tuple[float, float], ...]:
    """The SDK's joint ranges (rad) for an xArm6 X4 with this serial number (None or unreadable: the tighter)."""
    digits = (serial or "")[2:6]
    if digits.isdigit() and not 1305 <= int(digits) < 8500:
        return JOINT_RANGES_X4
    return JOINT_RANGES_X4_1305


def arm_limits(limits: Limits, axes: int | None, device_type: int | None, serial: str | None,
               ip: str) -> Limits:
    """`limits` with the joint ranges of the arm at `ip` (its axis count, type and serial as the SDK read
    them from the controller's version), less JOINT_MARGIN; a UserError for an arm the driver does not model."""
    if axes != XARM6_AXES or device_type != TYPE_X4:
        raise UserError(f"the arm at {ip} is a {axes}-axis xArm of type {device_type} (serial {serial}): this "
                        f"driver models the xArm6 type {TYPE_X4} only (drivers.kinematics)")
    ranges = tuple((lo + JOINT_MARGIN, hi - JOINT_MARGIN) for lo, hi in joint_ranges(serial))
    return replace(limits, joint_limits=ranges)


def reduced_joint_speed(limits: Limits) -> float:
    """rad/s for the controller's reduced joint speed: a margin over the planned limit (in servo mode the
    controller judges speed from command arrival times, which jitter), at most the arm's maximum."""
    return float(min(REDUCED_JOINT_SPEED_MARGIN * limits.max_joint_speed, MAX_REDUCED_JOINT_SPEED))
