"""The part of BT.CPP 4's script language that bt-runtime nodes express: assignments of literals
(`msg := 'hello'; n = 3`, each a SetBlackboard) and a test of one entry against a literal (`n == 3`,
`ready != true`, a CheckBlackboard). A literal is a number, a `'string'` or `true`/`false`; anything else
(arithmetic, `&&`, an enum or another entry on the right) is not read.

Hand-written (regular expressions over one statement at a time): no Python library reads BT.CPP scripts,
and this subset needs no parser of expressions.
"""

from __future__ import annotations

import re
from typing import Any

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_LITERAL = r"'[^']*'|-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|true|false"
_ASSIGNMENT = re.compile(rf"\s*({_NAME})\s*:?=\s*({_LITERAL})\s*")
_TEST = re.compile(rf"\s*({_NAME})\s*(==|!=)\s*({_LITERAL})\s*")
_STATEMENT = re.compile(r"(?:'[^']*'|[^;'])+")  # statements split at the `;` outside quotes


def _literal(text: str) -> Any:
    if text.startswith("'"):
        return text[1:-1]
    if text in ("true", "false"):
        return text == "true"
    number = float(text)
    return int(number) if re.fullmatch(r"-?\d+", text) else number


def assignments(code: str) -> list[tuple[str, Any]] | None:
    """The (entry, value) pairs of a script of literal assignments, or None for any other script."""
    statements = [s for s in _STATEMENT.findall(code) if s.strip()]
    matches = [m for s in statements if (m := _ASSIGNMENT.fullmatch(s))]
    if not statements or len(matches) < len(statements) or code.count("'") % 2:
        return None
    return [(m.group(1), _literal(m.group(2))) for m in matches]


def test(code: str) -> tuple[str, bool, Any] | None:
    """(entry, equal, value) of a script `entry == literal` (equal true) or `entry != literal`, or None."""
    match = _TEST.fullmatch(code)
    return (match.group(1), match.group(2) == "==", _literal(match.group(3))) if match else None
