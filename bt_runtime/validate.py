"""Checks of one node's parameters against its registered spec (types, required, choices, references)."""

from __future__ import annotations

import math
from typing import Any

from .blackboard import parse_ref
from .registry import NodeSpec, Param, did_you_mean

_JSON_TYPES = {
    "string": (str,), "integer": (int,), "number": (int, float), "boolean": (bool,),
    "array": (list,), "object": (dict,),
}


def type_problem(param: Param, value: Any) -> str | None:
    """Why `value` does not fit `param`, or None when it does. References fit any input."""
    is_ref = isinstance(value, str) and parse_ref(value) is not None
    if param.direction == "out":
        return None if is_ref else f"'{param.name}' is an output: it must name a blackboard entry like \"{{key}}\""
    if is_ref:
        return None if param.ref else f"'{param.name}' cannot be a blackboard reference"
    if value is None and not param.required:
        return None
    if param.type == "any":
        return None
    if param.type == "pose":
        return None if _is_pose(value) else (
            f"'{param.name}' must be a pose: {{position: [x, y, z], orientation: [qx, qy, qz, qw]}}, "
            f"a list of 7 numbers, or a \"{{key}}\" reference")
    allowed = _JSON_TYPES[param.type]
    if isinstance(value, bool) and bool not in allowed:
        return f"'{param.name}' must be {_article(param.type)}, not a boolean"
    if not isinstance(value, allowed):
        return f"'{param.name}' must be {_article(param.type)}, not {_describe(value)}"
    if isinstance(value, float) and not math.isfinite(value):  # NaN would pass every `minimum` (nan < 0 is False)
        return f"'{param.name}' must be a finite number, got {value}"
    if param.minimum is not None and value < param.minimum:
        return f"'{param.name}' must be at least {param.minimum}, got {value}"
    if param.choices and value not in param.choices:
        options = ", ".join(repr(c) for c in param.choices)
        return f"'{param.name}' must be one of {options}, got {value!r}{did_you_mean(str(value), map(str, param.choices))}"
    return None


def unknown_param_message(spec: NodeSpec, name: Any, extra: tuple[str, ...] = ()) -> str:
    known = [*spec.params, *extra]
    return f"unknown parameter '{name}' for {spec.type}{did_you_mean(str(name), known)}"


def _is_pose(value: Any) -> bool:
    if isinstance(value, list):
        return len(value) == 7 and all(_is_number(v) for v in value)
    if isinstance(value, dict):
        pos, ori = value.get("position"), value.get("orientation", [0, 0, 0, 1])
        return (isinstance(pos, list) and len(pos) == 3 and all(map(_is_number, pos))
                and isinstance(ori, list) and len(ori) == 4 and all(map(_is_number, ori))
                and set(value) <= {"position", "orientation", "frame"})
    return False


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _article(type_name: str) -> str:
    return {"integer": "an integer", "array": "a list", "object": "a mapping"}.get(type_name, f"a {type_name}")


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    return {str: "a string", int: "an integer", float: "a number", list: "a list", dict: "a mapping"}.get(
        type(value), type(value).__name__) + (f" ({value!r})" if isinstance(value, (str, int, float)) else "")
