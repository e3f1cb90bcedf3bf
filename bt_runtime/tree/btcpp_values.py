"""Parameter values as BT.CPP 4 XML attribute strings, and back, guided by the parameter's registered type.

BT.CPP ports are strings converted by the reading node (`convertFromString`): numbers as written,
`true`/`false`, vectors as `1;2;3`, and anything with a JSON converter as `json:{...}`. Written here:
`{key}` references, strings and pose names as they are, numbers and booleans plainly, flat lists of scalars for
`array`/`pose` parameters as `a;b;c`, and everything else (mappings, nested lists, a string of an `any`
parameter that would read back as a number or boolean) as `json:` plus JSON, so that a value written and
read back is the value that was written.
"""

from __future__ import annotations

import json
from typing import Any

JSON_PREFIX = "json:"
# Lists and mappings nested in one `json:` value (a pose is 1 or 2): a deeper one is refused before
# the checks and the loader, which recurse through values, meet it.
MAX_JSON_DEPTH = 32
_LIST_TYPES = ("array", "pose")
_TRUE, _FALSE = ("true", "1"), ("false", "0")


def encode(value: Any, type_name: str = "any") -> str:
    """The attribute text of `value` for a parameter of type `type_name` (a registry type)."""
    if isinstance(value, str):
        if type_name == "string" or _is_plain(value):
            return value
        return JSON_PREFIX + json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return json.dumps(value)
    if type_name in _LIST_TYPES and isinstance(value, list) and value and all(_plain_item(v) for v in value):
        return ";".join(encode(v) for v in value)
    return JSON_PREFIX + json.dumps(value)


def decode(text: str, type_name: str = "any") -> Any:
    """The value of attribute text for a parameter of type `type_name`; text that does not fit the type
    stays a string, for the tree checks to report. Raises ValueError for malformed `json:` text."""
    if text.startswith(JSON_PREFIX) and type_name != "string":
        try:
            value = json.loads(text[len(JSON_PREFIX):])
        except RecursionError:   # deeper than Python's recursion limit
            value = None
        else:
            if nesting(value) <= MAX_JSON_DEPTH:
                return value
        raise ValueError(f"nesting too deep (more than {MAX_JSON_DEPTH} levels of lists and mappings)")
    if type_name == "string" or _is_ref(text):
        return text
    if type_name == "boolean":
        lowered = text.lower()
        return True if lowered in _TRUE else False if lowered in _FALSE else text
    if type_name == "pose" and ";" not in text and isinstance(scalar(text), str):
        return text  # a pose name
    if type_name in _LIST_TYPES:
        return [scalar(item) for item in text.split(";")] if text else []
    return scalar(text)


def nesting(value: Any) -> int:
    """How many lists and mappings deep `value` is (0: a scalar), counted without recursion."""
    depth, level = 0, [value]
    while containers := [v for v in level if isinstance(v, (list, dict))]:
        depth += 1
        level = [item for v in containers for item in (v.values() if isinstance(v, dict) else v)]
    return depth


def scalar(text: str) -> Any:
    """An integer, number or boolean when the text is one, else the text."""
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _is_ref(text: str) -> bool:
    return text.startswith("{") and text.endswith("}")


def _is_plain(text: str) -> bool:
    """A string that reads back as itself without a `json:` prefix."""
    return not text.startswith(JSON_PREFIX) and scalar(text) == text and isinstance(scalar(text), str)


def _plain_item(value: Any) -> bool:
    if isinstance(value, str):
        return ";" not in value and value != "" and _is_plain(value)
    return isinstance(value, (int, float))
