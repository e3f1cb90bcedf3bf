"""Text from files and the bus made safe for a terminal: control characters shown as escapes.

A tree name, a node's feedback or a bus payload holding `ESC [2J` or `ESC ]0;...BEL` would otherwise clear
the screen, set the window title or draw fake lines; a right-to-left override would reorder what follows.
Every character in the C0 and C1 control ranges (newline and tab included: a name is one line), DEL and the
bidirectional controls is written as `\\xNN` or `\\uNNNN`.
"""

from __future__ import annotations

import re
from typing import Any

_UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def printable(text: Any) -> str:
    """`str(text)` with every control character escaped."""
    return _UNSAFE.sub(_escape, str(text))


def printable_lines(text: str) -> str:
    """`printable` line by line: the line breaks of a multi-line message stay."""
    return "\n".join(printable(line) for line in text.split("\n"))


def printable_data(value: Any) -> Any:
    """A copy of JSON-like `value` with `printable` applied to every string, keys included."""
    if isinstance(value, str):
        return printable(value)
    if isinstance(value, dict):
        return {printable_data(k): printable_data(v) for k, v in value.items()}
    if isinstance(value, list):
        return [printable_data(v) for v in value]
    return value
