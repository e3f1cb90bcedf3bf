"""The blackboard of one tree, instance scopes for subtrees, and `{key}` references.

Keys are absolute paths: `/object` at the root, `/pick#1/object` inside the first instance of the subtree
`pick`. A `Scope` maps the names a node uses to absolute keys: `{/key}` is always the root, a port
bound to `{outer}` aliases the outer key, anything else is local to the instance.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from typing import Any

_REF = re.compile(r"^\{(/?)([A-Za-z_][\w-]*)((?:\.[\w-]+)*)\}$")
_EMBEDDED = re.compile(r"\{\{|\}\}|\{(/?[A-Za-z_][\w-]*(?:\.[\w-]+)*)\}")
_MISSING = object()


class MissingEntry(LookupError):
    """A `{key}` reference to an entry that is not on the blackboard (the node fails, naming it)."""


class Blackboard:
    """Key-value store of one tree; every write is reported to the listeners (the flight recorder)."""

    def __init__(self, initial: dict[str, Any] | None = None):
        self._data: dict[str, Any] = {}
        self._listeners: list[Callable[[str, Any], None]] = []
        for key, value in (initial or {}).items():
            self.set(absolute(key), value)

    def get(self, key: str, default: Any = _MISSING) -> Any:
        try:
            return self._data[key]
        except KeyError:
            if default is _MISSING:
                raise MissingEntry(f"blackboard entry '{key}' is not set") from None
            return default

    def set(self, key: str, value: Any) -> None:
        self._data[key] = value
        for listener in self._listeners:
            listener(key, value)

    def unset(self, key: str) -> None:
        self._data.pop(key, None)

    def exists(self, key: str) -> bool:
        return key in self._data

    def items(self) -> Iterator[tuple[str, Any]]:
        return iter(list(self._data.items()))

    def subscribe(self, listener: Callable[[str, Any], None]) -> None:
        self._listeners.append(listener)

    def unsubscribe(self, listener: Callable[[str, Any], None]) -> None:
        self._listeners.remove(listener)


def absolute(key: str) -> str:
    return key if key.startswith("/") else "/" + key


class Scope:
    """Name resolution for the nodes of one tree instance (the root or a subtree instance)."""

    def __init__(self, board: Blackboard, prefix: str = "/", bindings: dict[str, str] | None = None):
        self.board = board
        self.prefix = prefix
        self.bindings = dict(bindings or {})

    def key(self, name: str) -> str:
        """Absolute key of `name` (`/x` is the root's `x`)."""
        if name.startswith("/"):
            return name
        return self.bindings.get(name) or self.prefix + name

    def child(self, prefix: str, bindings: dict[str, str]) -> Scope:
        return Scope(self.board, prefix, bindings)

    def get(self, name: str, default: Any = _MISSING) -> Any:
        return self.board.get(self.key(name), default)

    def set(self, name: str, value: Any) -> None:
        self.board.set(self.key(name), value)

    def exists(self, name: str) -> bool:
        return self.board.exists(self.key(name))


class Literal:
    """A parameter value without references."""

    __slots__ = ("value",)

    def __init__(self, value: Any):
        self.value = value

    def get(self, scope: Scope) -> Any:
        return self.value


class Ref:
    """A `{key}` or `{key.attr}` reference, read when `get` is called."""

    __slots__ = ("name", "path")

    def __init__(self, name: str, path: tuple[str, ...]):
        self.name = name
        self.path = path

    def get(self, scope: Scope) -> Any:
        value = scope.get(self.name)
        for part in self.path:
            value = _item(value, part, self)
        return value

    def __str__(self) -> str:
        return "{" + ".".join((self.name, *self.path)) + "}"


class Composite:
    """A list or mapping holding references somewhere inside."""

    __slots__ = ("items", "is_dict")

    def __init__(self, items, is_dict: bool):
        self.items = items
        self.is_dict = is_dict

    def get(self, scope: Scope) -> Any:
        if self.is_dict:
            return {k: v.get(scope) for k, v in self.items.items()}
        return [v.get(scope) for v in self.items]


def _item(value: Any, part: str, ref: Ref) -> Any:
    try:
        if isinstance(value, dict):
            return value[part]
        if isinstance(value, (list, tuple)) and part.lstrip("-").isdigit():
            return value[int(part)]
        return getattr(value, part)
    except (KeyError, IndexError, AttributeError):
        raise MissingEntry(f"'{part}' not found in blackboard entry {ref}") from None


def parse_ref(text: str) -> Ref | None:
    """The reference in a `"{key}"` string, or None when the string is not one."""
    m = _REF.match(text)
    if not m:
        return None
    root, name, path = m.groups()
    return Ref(root + name, tuple(p for p in path.split(".") if p))


def has_refs(text: str) -> bool:
    """Whether `text` names a blackboard entry: whole (`"{key}"`) or inside (`"uncap:{key}"`)."""
    return any(m.group(1) is not None for m in _EMBEDDED.finditer(text))


def interpolate(text: str, scope: Scope) -> str:
    """`text` with every embedded `{key}` replaced by the entry's text (`{{` and `}}` are braces)."""
    def replace(m: re.Match) -> str:
        if m.group(1) is None:
            return m.group(0)[0]
        return str(parse_ref("{" + m.group(1) + "}").get(scope))

    return _EMBEDDED.sub(replace, text)


class Interpolated:
    """A string with `{key}` references inside it, read (as text) when `get` is called."""

    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text

    def get(self, scope: Scope) -> str:
        return interpolate(self.text, scope)


def compile_value(value: Any):
    """A Literal, Ref, Interpolated or Composite for a raw YAML value.

    A whole-string `"{key}"` is a Ref (the entry keeps its type); a string with `{key}` inside is
    Interpolated (a string); `{{` and `}}` are literal braces in either kind of string."""
    if isinstance(value, str):
        ref = parse_ref(value)
        if ref is not None:
            return ref
        return Interpolated(value) if has_refs(value) else Literal(_EMBEDDED.sub(lambda m: m.group(0)[0], value))
    if isinstance(value, list):
        items = [compile_value(v) for v in value]
        return Composite(items, False) if any(not isinstance(v, Literal) for v in items) else Literal(
            [v.value for v in items])
    if isinstance(value, dict):
        items = {k: compile_value(v) for k, v in value.items()}
        if any(not isinstance(v, Literal) for v in items.values()):
            return Composite(items, True)
        return Literal({k: v.value for k, v in items.items()})
    return Literal(value)
