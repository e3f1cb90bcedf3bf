"""The blackboard of one tree, instance scopes for subtrees, and `{key}` references.

Keys are absolute paths: `/object` at the root, `/pick#1/object` inside the first instance of the subtree
`pick`. A `Scope` maps the names a node uses to absolute keys: `{/key}` is always the root, a port
bound to `{outer}` aliases the outer key, anything else is local to the instance.

Every entry keeps where its value came from (`source`: "set by --set t", "written by Wait 'w' at
FILE:LINE:COLUMN", ...), so that a value a node cannot use is reported with its origin (`origin_of`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator, Mapping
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
        self._sources: dict[str, str] = {}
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

    def set(self, key: str, value: Any, source: str = "") -> None:
        """Write an entry; `source` says where the value came from (see the module docstring)."""
        self._data[key] = value
        self._sources[key] = source
        for listener in self._listeners:
            listener(key, value)

    def source(self, key: str) -> str:
        """Where the entry's value came from ("" when whoever wrote it did not say)."""
        return self._sources.get(key, "")

    def copy(self) -> Blackboard:
        """The entries and their sources, without the listeners."""
        board = Blackboard()
        board._data, board._sources = dict(self._data), dict(self._sources)
        return board

    def unset(self, key: str) -> None:
        self._data.pop(key, None)
        self._sources.pop(key, None)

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

    def on(self, board: Blackboard) -> Scope:
        """The same names resolved on another board."""
        return Scope(board, self.prefix, self.bindings)

    def get(self, name: str, default: Any = _MISSING) -> Any:
        return self.board.get(self.key(name), default)

    def set(self, name: str, value: Any, source: str = "") -> None:
        self.board.set(self.key(name), value, source)

    def source(self, name: str) -> str:
        return self.board.source(self.key(name))

    def exists(self, name: str) -> bool:
        return self.board.exists(self.key(name))


class Literal:
    """A parameter value without references."""

    __slots__ = ("value",)

    def __init__(self, value: Any):
        self.value = value

    def get(self, scope: Scope) -> Any:
        return self.value

    def refs(self) -> list[Ref]:
        """The references read by `get`: none."""
        return []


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

    def refs(self) -> list[Ref]:
        return [self]

    def __str__(self) -> str:
        return "{" + ".".join((self.name, *self.path)) + "}"


class Composite:
    """A list or mapping holding references somewhere inside."""

    __slots__ = ("items", "is_dict")

    def __init__(self, items: list[Compiled] | dict[Any, Compiled], is_dict: bool):
        self.items: Any = items  # the dict when `is_dict`, else the list
        self.is_dict = is_dict

    def get(self, scope: Scope) -> Any:
        if self.is_dict:
            return {k: v.get(scope) for k, v in self.items.items()}
        return [v.get(scope) for v in self.items]

    def refs(self) -> list[Ref]:
        return [ref for v in (self.items.values() if self.is_dict else self.items) for ref in v.refs()]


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


def _embedded_ref(m: re.Match[str]) -> Ref:
    """The reference an `_EMBEDDED` match with a key names."""
    ref = parse_ref("{" + m.group(1) + "}")
    if ref is None:  # _EMBEDDED matches the reference syntax only
        raise ValueError(f"not a blackboard reference: {m.group(0)!r}")
    return ref


def interpolate(text: str, scope: Scope) -> str:
    """`text` with every embedded `{key}` replaced by the entry's text (`{{` and `}}` are braces)."""
    def replace(m: re.Match[str]) -> str:
        if m.group(1) is None:
            return m.group(0)[0]  # a doubled brace
        return str(_embedded_ref(m).get(scope))

    return _EMBEDDED.sub(replace, text)


class Interpolated:
    """A string with `{key}` references inside it, read (as text) when `get` is called."""

    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text

    def get(self, scope: Scope) -> str:
        return interpolate(self.text, scope)

    def refs(self) -> list[Ref]:
        return [_embedded_ref(m) for m in _EMBEDDED.finditer(self.text) if m.group(1) is not None]


Compiled = Literal | Ref | Interpolated | Composite  # a parameter's value as nodes read it (`get`, `refs`)


def compile_value(value: Any) -> Compiled:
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
        literals = [v.value for v in items if isinstance(v, Literal)]
        return Composite(items, False) if len(literals) < len(items) else Literal(literals)
    if isinstance(value, dict):
        entries = {k: compile_value(v) for k, v in value.items()}
        values = {k: v.value for k, v in entries.items() if isinstance(v, Literal)}
        return Composite(entries, True) if len(values) < len(entries) else Literal(values)
    return Literal(value)


def origin_of(value: Compiled, scope: Scope) -> str:
    """The references a compiled value reads and where their entries came from: `{t} (set by --set t)`,
    `{view} = /v (...)` for a subtree port bound to another entry, several joined by "and"."""
    def one(ref: Ref) -> str:
        alias = f" = {scope.key(ref.name)}" if ref.name in scope.bindings else ""
        return f"{ref}{alias} ({scope.source(ref.name) or 'its writer did not say where from'})"

    return " and ".join(map(one, value.refs()))


class Overrides(dict[str, Any]):
    """Entries given for one run over a tree's `blackboard:`, with where each came from: `origins[key]`
    names the option ("--set t", "--preset thesis (pour_drink)"); `optional` holds the keys a tree may
    lack (a preset's, written for many trees), which a tree that does not have them ignores. Made from
    another Overrides, it keeps their origins."""

    def __init__(self, entries: Mapping[str, Any] | Iterable[tuple[str, Any]] = (),
                 origins: dict[str, str] | None = None, optional: Iterable[str] = ()):
        super().__init__(entries)
        self.origins = {**getattr(entries, "origins", {}), **(origins or {})}
        self.optional = set(getattr(entries, "optional", ())) | set(optional)

    def merged(self, entries: dict[str, Any], origins: dict[str, str], optional: bool = False) -> Overrides:
        """These entries with `entries` over them, from `origins` (optional ones with `optional`)."""
        keys = set(entries)
        return Overrides({**self, **entries}, {**self.origins, **origins},
                         self.optional | keys if optional else self.optional - keys)
