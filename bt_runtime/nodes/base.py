"""What a node factory receives, and `Leaf`, the base class of action and condition nodes."""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import Status

from ..core.blackboard import Literal, MissingEntry, Ref, Scope, origin_of
from ..core.context import Context, MissingService, missing
from ..core.registry import NodeSpec
from ..core.validate import value_problem


class NodeFailure(Exception):
    """Raised inside a `Leaf` to fail the node with this message as its feedback."""


@dataclass
class NodeArgs:
    """Everything a factory needs: compiled parameter values (defaults filled in), scope and context."""

    spec: NodeSpec
    name: str
    params: dict[str, Any]  # name -> Literal | Ref | Composite
    scope: Scope
    context: Context
    location: str = ""  # FILE:LINE:COLUMN of the node, for messages
    children: list[py_trees.behaviour.Behaviour] = field(default_factory=list)
    given: frozenset[str] = frozenset()  # the parameters written in the file
    outer_scope: Scope | None = None  # a subtree instance's caller scope
    branches: dict[str, Any] = field(default_factory=dict)  # the built children by parameter (NodeDecl.branches)

    def literal(self, name: str) -> Any:
        """The value of a parameter that must not be a reference (checked by validation)."""
        return self.params[name].get(self.scope)


GUARDED_ERRORS = (MissingEntry, MissingService, NodeFailure)


# NodeMixin is mixed into py_trees behaviours (before them in the bases): for the type checker it is one.
if TYPE_CHECKING:
    _Behaviour = py_trees.behaviour.Behaviour
else:
    _Behaviour = object


class NodeMixin(_Behaviour):
    """Parameter access for behaviours built from a tree file (leaves and the runtime's decorators).

    `self.p(name)` reads a parameter now (so `{key}` references are read when called: in `initialise`
    for actions, in `update` for conditions) and checks what a reference gave against the parameter's
    spec, as the file's literals were (a bad value fails the node naming the parameter, the reference and
    where its entry came from); `self.write(name, value)` writes the blackboard entry an
    output parameter names. A missing entry, a missing service or a `NodeFailure` raised while ticking
    fails the node with the message as feedback instead of crashing the run; subclasses add their own
    error types to `expected_errors`.

    `needs` names the backend's services the node uses (`self.service(name)`, which refuses one not
    named there): a run checks, before its first tick, that its backend provides every service its
    nodes need (`missing_services`).
    """

    expected_errors: tuple[type[BaseException], ...] = ()
    needs: tuple[str, ...] = ()

    def bind(self, args: NodeArgs) -> None:
        self.args = args
        self.context = args.context

    def service(self, name: str) -> Any:
        """The backend's service `name`, which the node's `needs` declares (a node using one it does not
        declare is a bug in it: the run's check before the first tick would not have seen it)."""
        if name not in self.needs:
            raise RuntimeError(f"{type(self).__name__} uses the service '{name}' without declaring it in "
                                   f"`needs` {self.needs}")
        return self.context.service(name)

    def p(self, name: str) -> Any:
        compiled = self.args.params[name]
        value = compiled.get(self.args.scope)
        param = self.args.spec.params[name]
        if not isinstance(compiled, Literal) and param.direction == "in":
            problem = value_problem(param, value)
            if problem:
                raise NodeFailure(f"{problem}, read from {origin_of(compiled, self.args.scope)}")
        return value

    def write(self, name: str, value: Any) -> None:
        target = self.args.params[name]
        if not isinstance(target, Ref):
            raise NodeFailure(f"output '{name}' must name a blackboard entry like \"{{key}}\"")
        self.args.scope.set(target.name, value, self.writer())

    def writer(self) -> str:
        """The source of the entries this node writes: "written by TYPE 'name' at FILE:LINE:COLUMN"."""
        return f"written by {self.args.spec.type} '{self.name}' at {self.args.location}"

    def has(self, name: str) -> bool:
        """True when the parameter was given (or has a default other than None)."""
        value = self.args.params.get(name)
        return value is not None and not (isinstance(value, Literal) and value.value is None)

    def given(self, name: str) -> bool:
        """True when the parameter was given and its value now is not null (a reference may name a null
        entry: a subtree port left at its default)."""
        return self.has(name) and self.p(name) is not None

    def now(self) -> float:
        return self.context.clock.now()

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        guarded: tuple[type[BaseException], ...] = (*GUARDED_ERRORS, *self.expected_errors)
        try:
            yield from super().tick()
        except guarded as exc:
            self.feedback_message = str(exc)
            self.stop(Status.FAILURE)
            yield self


class Leaf(NodeMixin, py_trees.behaviour.Behaviour):
    """Base of action and condition nodes, following py_trees' initialise / update / terminate."""

    def __init__(self, args: NodeArgs):
        super().__init__(args.name)
        self.bind(args)


def set_tags(node: py_trees.behaviour.Behaviour, node_type: str, location: str, yaml_params: dict[str, Any]) -> None:
    """Tag a behaviour built from a tree file with its YAML type, FILE:LINE:COLUMN and parameters as written
    (`node.node_type`, `node.location`, `node.yaml_params`): py_trees' Behaviour declares no such fields,
    so they are set here and read with `tag`."""
    for name, value in (("node_type", node_type), ("location", location), ("yaml_params", yaml_params)):
        setattr(node, name, value)


def tag(node: py_trees.behaviour.Behaviour, name: str) -> Any:
    """A tag `set_tags` gave the node (AttributeError for a node not built from a tree file)."""
    return getattr(node, name)


def missing_services(root: py_trees.behaviour.Behaviour, services: Collection[str]) -> list[str]:
    """`FILE:LINE:COLUMN: message` for each service the built tree's nodes need (`needs`) that `services`
    lacks, at the first node needing it."""
    first: dict[str, list[py_trees.behaviour.Behaviour]] = {}
    for node in root.iterate():
        for name in getattr(node, "needs", ()):
            if name not in services:
                first.setdefault(name, []).append(node)
    return [f"{tag(nodes[0], 'location')}: {tag(nodes[0], 'node_type')}"
            f"{f' (and {len(nodes) - 1} more nodes)' if len(nodes) > 1 else ''} needs a {missing(name, services)}"
            for name, nodes in first.items()]
