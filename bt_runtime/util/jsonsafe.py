"""Turning blackboard values (numpy arrays, dataclasses, poses, ...) into JSON-compatible values."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


def to_jsonable(value: Any, depth: int = 0) -> Any:
    """A JSON-compatible copy of `value`; what has no JSON form becomes its `repr`."""
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if depth > 8:
        return repr(value)
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), depth + 1)
    if isinstance(value, np.generic):
        return to_jsonable(value.item(), depth + 1)
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, depth + 1) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [to_jsonable(v, depth + 1) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)}
    to_json = getattr(value, "to_json", None)
    if callable(to_json):
        return to_jsonable(to_json(), depth + 1)
    return repr(value)
