"""Checks of one node's parameters against its registered spec (types, required, choices, references)."""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

from .blackboard import has_refs, parse_ref
from .poses import FORMS, is_number, pose_problem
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
    if isinstance(value, str) and has_refs(value):  # "text {key} text": a string read when the node starts
        if not param.ref:
            return f"'{param.name}' cannot hold blackboard references (write {{{{ and }}}} for braces)"
        return None if param.type in ("string", "any") else f"'{param.name}' must be {_article(param.type)}, " \
            "not a string with references inside"
    return value_problem(param, value)


def value_problem(param: Param, value: Any) -> str | None:
    """Why a value does not fit `param` (its type; numbers finite, within its range; its choices), or None
    when it does: a literal of a file once its references are told apart, or a value as a node reads it."""
    if value is None and not param.required:
        return None
    if param.type == "pose":
        problem = pose_problem(value)
        return None if problem is None else f"'{param.name}': {problem}; it must be {FORMS} or a \"{{key}}\""
    if param.type != "any":
        allowed = _JSON_TYPES[param.type]
        if isinstance(value, bool) and bool not in allowed:
            return f"'{param.name}' must be {_article(param.type)}, not a boolean"
        if not isinstance(value, allowed):
            return f"'{param.name}' must be {_article(param.type)}, not {_describe(value)}"
    bad = non_finite(value)
    if bad is not None:
        # NaN would pass every `minimum` (nan < 0 is False); a 400-digit integer would fail on float()
        where, number = bad
        return f"'{param.name}' must be a finite number, got {number}" if not where else \
            f"'{param.name}' must hold finite numbers only, got {number} at {where}"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        problem = _range_problem(param, value)
        if problem:
            return problem
    if param.choices:
        return choice_problem(param.name, value, param.choices)
    return None


def _range_problem(param: Param, value: float) -> str | None:
    if param.minimum is not None and value < param.minimum:
        return f"'{param.name}' must be at least {param.minimum:g}, got {value:g}"
    if param.exclusive_minimum is not None and value <= param.exclusive_minimum:
        return f"'{param.name}' must be more than {param.exclusive_minimum:g}, got {value:g}"
    if param.maximum is not None and value > param.maximum:
        return f"'{param.name}' must be at most {param.maximum:g}, got {value:g}"
    return None


def non_finite(value: Any) -> tuple[str, str] | None:
    """(where, the number as text) of the first number in `value` that no float holds finitely (NaN, an
    infinity, a 400-digit integer), where being "" for `value` itself and like "[2]" or "[bottle]" inside
    lists and mappings; None when there is none. A container met again (a YAML alias) is walked once."""
    stack, seen = [("", value)], set()
    while stack:
        where, item = stack.pop()
        if isinstance(item, (int, float)) and not isinstance(item, bool):
            if not is_number(item):
                return where, str(item) if isinstance(item, float) else \
                    f"an integer of {int(abs(item).bit_length() * math.log10(2)) + 1} digits"
        elif isinstance(item, (list, tuple, dict)) and id(item) not in seen:
            seen.add(id(item))
            entries = item.items() if isinstance(item, dict) else enumerate(item)
            stack.extend(reversed([(f"{where}[{k}]", v) for k, v in entries]))
    return None


def case_text(value: Any) -> str:
    """The text a Switch compares with its case labels: booleans as YAML writes them, else `str`."""
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def choice_problem(name: str, value: Any, choices: Collection[Any]) -> str | None:
    """Why `value` is not one of `choices` (with a did-you-mean hint), or None when it is."""
    if value in choices:
        return None
    options = ", ".join(repr(c) for c in choices)
    return f"'{name}' must be one of {options}, got {value!r}{did_you_mean(str(value), map(str, choices))}"


def unknown_param_message(spec: NodeSpec, name: Any, extra: tuple[str, ...] = ()) -> str:
    known = [*spec.params, *extra]
    return f"unknown parameter '{name}' for {spec.type}{did_you_mean(str(name), known)}"


def _article(type_name: str) -> str:
    return {"integer": "an integer", "array": "a list", "object": "a mapping"}.get(type_name, f"a {type_name}")


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    return {str: "a string", int: "an integer", float: "a number", list: "a list", dict: "a mapping"}.get(
        type(value), type(value).__name__) + (f" ({value!r})" if isinstance(value, (str, int, float)) else "")
