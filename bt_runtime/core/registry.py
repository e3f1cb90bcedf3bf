"""The node-type registry: the one source of truth for validation, the JSON Schema and the node reference.

A node type registers with a parameter spec::

    @register_node("Wait", kind="action", doc="Running until `seconds` of runner time have passed.",
                   params=[Param("seconds", "number", required=True, minimum=0, doc="how long")])
    class Wait(Leaf): ...

Plugins register from modules named in the entry-point group ``bt_runtime.nodes`` or in a tree file's
``plugins:`` list; importing the module runs its ``register_node`` calls.
"""

from __future__ import annotations

import difflib
import importlib
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, TypeVar

KINDS = ("action", "condition", "composite", "decorator", "subtree")
TYPES = ("string", "integer", "number", "boolean", "array", "object", "pose", "any", "node", "nodes", "cases")
CHILD_TYPES = ("node", "nodes", "cases")  # parameters holding child nodes: one, a list, a mapping label -> node
MAX_SECONDS = 86_400.0  # a day: the longest wait, timeout or age a tree may give in runner time


class _NoDefault:
    """The default of a parameter without one. Unpickled, it is the same object again (a checked tree
    is pickled to the processes that evaluate it): a plain object() would come back as a default."""

    def __reduce__(self) -> str:
        return "_NO_DEFAULT"

    def __repr__(self) -> str:
        return "<no default>"


_NO_DEFAULT = _NoDefault()


@dataclass(frozen=True)
class Param:
    """One parameter of a node type.

    `type` is one of TYPES; `direction` is "in" or "out" (an output names the blackboard entry the node
    writes, so its value must be a `"{key}"`). Inputs may be `"{key}"` references unless `ref=False`.
    `minimum`, `exclusive_minimum` and `maximum` bound a number (as JSON Schema's keywords do); a value is
    checked against the spec where it is written and, read through a reference, when the node reads it.
    `names_entry` ("read" or "write") marks a plain name of a blackboard entry that the node reads or
    writes (SetBlackboard's `key`): such entries belong to the tree (see `loader.check_entries`).
    """

    name: str
    type: str = "any"
    default: Any = _NO_DEFAULT
    required: bool = False
    direction: str = "in"
    doc: str = ""
    choices: tuple[Any, ...] = ()
    minimum: float | None = None
    ref: bool = True
    maximum: float | None = None
    exclusive_minimum: float | None = None
    names_entry: str = ""

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"parameter {self.name}: unknown type {self.type!r}")
        if self.direction not in ("in", "out"):
            raise ValueError(f"parameter {self.name}: direction must be 'in' or 'out'")
        if self.names_entry not in ("", "read", "write"):
            raise ValueError(f"parameter {self.name}: names_entry must be 'read' or 'write'")

    @property
    def has_default(self) -> bool:
        return self.default is not _NO_DEFAULT


NAME_PARAM = Param("name", "string", doc="the name monitors show (defaults to the node type)", ref=False)


@dataclass
class NodeSpec:
    """A registered node type: its parameters and the factory that builds a py_trees behaviour."""

    type: str
    kind: str
    factory: Callable[..., Any]
    params: dict[str, Param] = field(default_factory=dict)
    doc: str = ""
    aliases: tuple[str, ...] = ()
    module: str = ""
    check: Callable[[dict[str, Any]], list[str]] | None = None  # extra checks on the given parameters

    @property
    def child_params(self) -> list[Param]:
        """The parameters holding child nodes (`children`, `child`, a Switch's `cases` and `default`), in
        the order the children are built; empty for leaves."""
        return [p for p in self.params.values() if p.type in CHILD_TYPES]


class Registry:
    """Node types by name (aliases included)."""

    def __init__(self) -> None:
        self._specs: dict[str, NodeSpec] = {}
        self._loaded_plugins: set[str] = set()
        self._entry_point_warnings: dict[str, list[str]] = {}

    def add(self, spec: NodeSpec) -> None:
        for name in (spec.type, *spec.aliases):
            old = self._specs.get(name)
            if old is not None and old.factory is not spec.factory:
                raise ValueError(f"node type {name!r} registered twice ({old.module} and {spec.module})")
            self._specs[name] = spec

    def get(self, name: str) -> NodeSpec | None:
        return self._specs.get(name)

    def spec(self, name: str) -> NodeSpec:
        """The spec of a type known to be registered (a KeyError naming it if not)."""
        spec = self._specs.get(name)
        if spec is None:
            raise KeyError(f"node type '{name}' is not registered{self.suggest(name)}")
        return spec

    def __contains__(self, name: str) -> bool:
        return name in self._specs

    def names(self) -> list[str]:
        return sorted(self._specs)

    def specs(self) -> list[NodeSpec]:
        """Every spec once (aliases folded), sorted by type name."""
        unique = {id(s): s for s in self._specs.values()}
        return sorted(unique.values(), key=lambda s: s.type)

    def suggest(self, name: str) -> str:
        return did_you_mean(name, self.names())

    def load_plugin(self, module: str) -> None:
        """Import a plugin module (its import registers its node types). Raises ImportError."""
        if module in self._loaded_plugins:
            return
        importlib.import_module(module)
        self._loaded_plugins.add(module)

    def load_entry_points(self, group: str = "bt_runtime.nodes") -> list[str]:
        """Import every installed plugin of `group`; returns one warning per plugin that failed to import.

        A declared plugin module that does not exist (an optional part not installed) is skipped quietly.
        """
        if group in self._entry_point_warnings:
            return self._entry_point_warnings[group]
        warnings: list[str] = []
        self._entry_point_warnings[group] = warnings
        for ep in entry_points(group=group):
            try:
                self.load_plugin(ep.value)
            except ModuleNotFoundError as exc:
                if exc.name != ep.value:  # the plugin exists but something it imports is missing
                    warnings.append(f"plugin {ep.name} ({ep.value}) not loaded: {exc}")
            except Exception as exc:  # a broken plugin must not take the core down
                warnings.append(f"plugin {ep.name} ({ep.value}) not loaded: {exc}")
        return warnings


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """` (did you mean 'X'?)` for the closest candidate, or an empty string."""
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


REGISTRY = Registry()


_Factory = TypeVar("_Factory", bound=Callable[..., Any])


def register_node(type_name: str, *, kind: str, params: Iterable[Param] = (), doc: str = "",
                  aliases: Iterable[str] = (), check: Callable[[dict[str, Any]], list[str]] | None = None,
                  registry: Registry | None = None) -> Callable[[_Factory], _Factory]:
    """Class or function decorator registering a node type; see the module docstring.

    The factory is called as ``factory(args)`` with a `bt_runtime.nodes.base.NodeArgs`. `check`, when
    given, receives the parameters written in the file and returns a list of problems (messages).
    """
    if kind not in KINDS:
        raise ValueError(f"{type_name}: unknown kind {kind!r}")

    def decorate(factory: _Factory) -> _Factory:
        spec_params = {p.name: p for p in (NAME_PARAM, *params)}
        first_doc = (doc or (factory.__doc__ or "")).strip().splitlines()
        (registry or REGISTRY).add(NodeSpec(
            type=type_name, kind=kind, factory=factory, params=spec_params,
            doc=first_doc[0] if first_doc else "", aliases=tuple(aliases),
            module=getattr(factory, "__module__", "") or sys.modules["__main__"].__name__, check=check,
        ))
        return factory

    return decorate
