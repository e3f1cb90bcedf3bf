"""Pose values of tree files: checking them, turning roll/pitch/yaw into quaternions, and pose names;
and the tool's orientation for a side grasp, which perception, the simulated teacher and the tests share.

A pose is written as a mapping `{position: [x, y, z]}` (m, base frame) with at most one of
`orientation: [qx, qy, qz, qw]` (the project's scalar-last order, as scipy's `Rotation.from_quat`) and
`rpy_deg: [roll, pitch, yaw]` (degrees, extrinsic x-y-z: the xArm SDK's convention, scipy's
`Rotation.from_euler("xyz", ..., degrees=True)`), optionally `frame`; or as 7 numbers
`[x, y, z, qx, qy, qz, qw]`; or, where a parameter's type is `pose`, as the name of an entry of the
file's `poses:` section. Nodes only ever see `position` and `orientation`: `canonical` converts.
A `poses:` entry may instead be `{place: NAME}`: the cell's place of that name (the person's handover spot),
which the backend's service "places" (`Places`) gives when the tree is built for it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.spatial.transform import Rotation

from .blackboard import Compiled, MissingEntry, Ref, Scope
from .registry import did_you_mean

POSE_KEYS = ("position", "orientation", "rpy_deg", "frame")
PLACE = "place"   # the key of a `poses:` entry naming the cell's place
NAME = re.compile(r"^[A-Za-z_][\w-]*$")
UNIT_TOLERANCE = 1e-3  # how far a written quaternion's norm may be from 1 (4 decimals are 1e-4 off)
FORMS = ("a pose: a name from `poses:`, {position: [x, y, z], rpy_deg: [roll, pitch, yaw]}, "
         "{position: [x, y, z], orientation: [qx, qy, qz, qw]}, [x, y, z, qx, qy, qz, qw]")


def pose_problem(value: Any, names: bool = True) -> str | None:
    """Why `value` is not a pose literal (or, with `names`, a pose name), or None when it is one."""
    if isinstance(value, str):
        return None if names and NAME.match(value) else f"'{value}' is not a pose name"
    if isinstance(value, list):
        return None if len(value) == 7 and all(map(is_number, value)) else "a pose list has 7 numbers"
    if not isinstance(value, dict):
        return "not a pose"
    unknown = [str(k) for k in value if k not in POSE_KEYS]
    if unknown:
        return f"unknown pose key '{unknown[0]}'{did_you_mean(unknown[0], POSE_KEYS)}"
    if not _numbers(value.get("position"), 3):
        return "'position' must be 3 numbers [x, y, z] (m)"
    if "orientation" in value and "rpy_deg" in value:
        return "give one of 'orientation' and 'rpy_deg'"
    if "rpy_deg" in value and not _numbers(value["rpy_deg"], 3):
        return "'rpy_deg' must be 3 numbers [roll, pitch, yaw] (degrees)"
    if "orientation" in value:
        if not _numbers(value["orientation"], 4):
            return "'orientation' must be 4 numbers [qx, qy, qz, qw]"
        norm = math.sqrt(sum(q * q for q in value["orientation"]))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            return f"'orientation' must be a unit quaternion [qx, qy, qz, qw] (its norm is {norm:.4g})"
    if "frame" in value and not isinstance(value["frame"], str):
        return "'frame' must be a string"
    return None


class UnknownPlace(MissingEntry):
    """A pose names the cell's place, and no backend named the cell's places when the tree was built (a
    check before a backend starts cannot know them)."""


@runtime_checkable
class Places(Protocol):
    """The service "places": the named places of the cell a tree runs in (poses in the base frame, as
    `canonical` gives them), where a tree's `{place: NAME}` poses come from."""

    def place(self, name: str) -> dict[str, Any] | None:
        """The place's pose `{position, orientation}`, or None when the cell has no place of that name."""
        ...

    def names(self) -> list[str]:
        """The names of every place of the cell."""
        ...


def place_problem(value: Any) -> str | None:
    """Why `value` (a `poses:` entry with the key `place`) is not `{place: NAME}`, or None when it is."""
    extra = [str(k) for k in value if k != PLACE]
    if extra:
        return f"a place is written {{place: NAME}} alone, without '{extra[0]}'"
    return None if isinstance(value[PLACE], str) and NAME.match(value[PLACE]) else "'place' must name a place (a word)"


def canonical(value: Any) -> Any:
    """A pose mapping with `rpy_deg` as one with `orientation` (xyzw); anything else unchanged."""
    if not isinstance(value, dict) or "rpy_deg" not in value:
        return value
    out = {k: v for k, v in value.items() if k != "rpy_deg"}
    out["orientation"] = [round(float(q), 9) for q in
                          Rotation.from_euler("xyz", value["rpy_deg"], degrees=True).as_quat()]
    return out


class PoseValue:
    """A compiled pose parameter whose value may name a pose: `{key}` entries holding a name (or an
    `rpy_deg` pose) are resolved when read."""

    __slots__ = ("inner", "poses")

    def __init__(self, inner: Compiled, poses: dict[str, dict[str, Any]]):
        self.inner = inner
        self.poses = poses

    def get(self, scope: Scope) -> Any:
        return resolve(self.inner.get(scope), self.poses)

    def refs(self) -> list[Ref]:
        return self.inner.refs()


def resolve(value: Any, poses: dict[str, dict[str, Any]]) -> Any:
    """The canonical pose of a pose value: a name is looked up in `poses` (MissingEntry if unknown)."""
    if isinstance(value, str):
        if value not in poses:
            raise MissingEntry(f"'{value}' is not a pose name{did_you_mean(value, poses)}")
        if PLACE in poses[value]:
            raise UnknownPlace(f"pose '{value}' is the cell's place '{poses[value][PLACE]}', and no backend named "
                               "the cell's places when the tree was built")
        return poses[value]
    return canonical(value)


def side_grasp(direction: Sequence[float] | np.ndarray) -> Rotation:
    """The tool's orientation grasping from the side while moving horizontally along `direction` (x, y):
    its approach axis z along it, its x axis up, so the fingers (along tool y) close horizontally."""
    approach = np.array([direction[0], direction[1], 0.0]) / np.hypot(direction[0], direction[1])
    up = np.array([0.0, 0.0, 1.0])
    return Rotation.from_matrix(np.column_stack([up, np.cross(approach, up), approach]))


def _numbers(value: Any, n: int) -> bool:
    return isinstance(value, list) and len(value) == n and all(map(is_number, value))


def is_number(v: Any) -> bool:
    """A finite real number that a float can hold (not a bool, not NaN or an infinity, no 400-digit integer)."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond 1.8e308
        return False
