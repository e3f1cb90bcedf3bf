"""The gripper's units, in one place: the xArm's vendor scale, 0 (closed) to 850 (open), and the finger
gap those units stand for (0 to 85 mm). Every part that commands, simulates or checks the gripper uses
these names instead of the literal."""

from __future__ import annotations

CLOSED = 0.0         # vendor units: the fingers shut
OPEN = 850.0         # vendor units: fully open
OPENING_M = 0.085    # m: the finger gap at OPEN
RANGE = f"{CLOSED:g} (closed) .. {OPEN:g} (open)"  # for messages


def to_metres(units: float) -> float:
    """The finger gap in metres for a gripper position in vendor units."""
    return units / OPEN * OPENING_M


def from_metres(gap_m: float) -> float:
    """The gripper position in vendor units for a finger gap in metres (an object's width)."""
    return gap_m / OPENING_M * OPEN


def in_range(units: float) -> bool:
    """Whether `units` is a gripper position the arm accepts (CLOSED..OPEN)."""
    return CLOSED <= units <= OPEN
