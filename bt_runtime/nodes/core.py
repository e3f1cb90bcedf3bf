"""The core node types of tree-format.md: py_trees' own composites and decorators where their semantics
match, and what py_trees lacks (Switch, TryCatch, ForEach, a Timeout and a Wait on runner time,
blackboard nodes)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import OneShotPolicy, ParallelPolicy, Status

from ..core.blackboard import Compiled, Ref, Scope, origin_of
from ..core.registry import MAX_SECONDS, Param, register_node
from ..core.validate import case_text, choice_problem
from .base import GUARDED_ERRORS, Leaf, NodeArgs, NodeFailure, NodeMixin

log = logging.getLogger("bt_runtime.tree")

CHILDREN = Param("children", "nodes", required=True, doc="the child nodes, at least one", ref=False)
CHILD = Param("child", "node", required=True, doc="the decorated node", ref=False)


# -- composites -----------------------------------------------------------------------------------------
@register_node("Sequence", kind="composite", params=[
    CHILDREN, Param("memory", "boolean", default=True, ref=False, doc="resume at the running child")],
    doc="Ticks children in order; fails at the first failure; with memory it resumes at the running child.")
def sequence(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Sequence(a.name, memory=a.literal("memory"), children=a.children)


@register_node("ReactiveSequence", kind="composite", params=[CHILDREN],
               doc="Sequence without memory: re-checks earlier children every tick, halting later ones.")
def reactive_sequence(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Sequence(a.name, memory=False, children=a.children)


@register_node("Fallback", kind="composite", aliases=("Selector",), params=[
    CHILDREN, Param("memory", "boolean", default=False, ref=False,
                    doc="resume at the running child (default true in a version 2 file)")],
    doc="Ticks children in order until one does not fail; with memory it resumes at the running child.")
def fallback(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Selector(a.name, memory=a.literal("memory"), children=a.children)


@register_node("ReactiveFallback", kind="composite", params=[CHILDREN],
               doc="Fallback without memory: re-checks earlier children every tick, halting later ones.")
def reactive_fallback(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Selector(a.name, memory=False, children=a.children)


@register_node("Parallel", kind="composite", params=[
    CHILDREN, Param("success", "string", default="all", choices=("all", "one"), ref=False,
                    doc="succeed when all children or one child succeeded")],
    doc="Ticks all children each tick; fails when one fails.")
def parallel(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    # synchronise: children that already succeeded are not re-run while the others finish
    policy = (ParallelPolicy.SuccessOnAll(synchronise=True) if a.literal("success") == "all"
              else ParallelPolicy.SuccessOnOne())
    return py_trees.composites.Parallel(a.name, policy=policy, children=a.children)


class _SwitchTick(py_trees.composites.Composite):
    """Switch's tick (below NodeMixin, which turns a missing entry into a failure with its message)."""

    cases: dict[str, py_trees.behaviour.Behaviour]  # set by Switch, as NodeMixin's `p`
    default: py_trees.behaviour.Behaviour | None
    if TYPE_CHECKING:
        def p(self, name: str) -> Any: ...

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            for child in self.children:
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            value = self.p("variable")  # read when the Switch starts; the route holds until it finishes
            label = case_text(value)
            chosen = self.current_child = self.cases.get(label, self.default)
            if chosen is None:
                self.feedback_message = f"no case for {value!r} (cases: {', '.join(self.cases)})"
                self.stop(Status.FAILURE)
                yield self
                return
            self.feedback_message = f"case {label}" if label in self.cases else f"default ({value!r})"
        route = self.current_child
        if route is None:  # chosen above, held while running (py_trees clears it only when stopped)
            raise RuntimeError(f"Switch '{self.name}' is running without a chosen case")
        yield from route.tick()
        if route.status == Status.RUNNING:
            self.status = Status.RUNNING
        else:
            self.stop(route.status)
        yield self


@register_node("Switch", kind="composite", params=[
    Param("variable", "any", required=True, doc="the value to route on, usually a \"{key}\"; read when the Switch starts"),
    Param("cases", "cases", required=True, doc="case value: node; the value is compared as text"),
    Param("default", "node", doc="the node for any other value (none: the Switch fails)")],
    doc="Runs the one child whose case equals `variable` (or `default`) and returns its result; the others stay idle.")
class Switch(NodeMixin, _SwitchTick):
    """Routes on a value: only the chosen child runs, so the cases not taken never tick (nor fail)."""

    def __init__(self, a: NodeArgs):
        super().__init__(a.name, children=a.children)
        self.bind(a)
        self.cases = a.branches["cases"]  # label (text, see case_text) -> child
        self.default = a.branches.get("default")

    def child_role(self, child: py_trees.behaviour.Behaviour) -> str:
        """The case label that routes to `child`, or "default"."""
        return next((label for label, node in self.cases.items() if node is child), "default")


@register_node("TryCatch", kind="composite", params=[
    Param("try", "nodes", required=True, doc="run in order, as a Sequence with memory", ref=False),
    Param("catch", "node", required=True, doc="run to its end when a `try` node fails", ref=False)],
    doc="Runs `try` in order; on a failure runs `catch` to its end and then fails with the original cause.")
class TryCatch(NodeMixin, py_trees.composites.Composite):
    """Try, and clean up on failure: once a `try` node has failed only `catch` is ticked until it has
    finished (whatever ticks above), then the node fails with the try's failure as feedback."""

    def __init__(self, a: NodeArgs):
        super().__init__(a.name, children=a.children)
        self.bind(a)
        self.tries, self.catch = a.children[:-1], a.children[-1]
        self.index = 0
        self.cause: str | None = None

    def child_role(self, child: py_trees.behaviour.Behaviour) -> str:
        return "catch" if child is self.catch else "try"

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            for child in self.children:
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            self.index, self.cause = 0, None
        while self.cause is None and self.index < len(self.tries):
            child = self.current_child = self.tries[self.index]
            yield from child.tick()
            if child.status == Status.RUNNING:
                self.status = Status.RUNNING
                yield self
                return
            if child.status == Status.FAILURE:
                self.cause = failure_cause(child)
            else:
                self.index += 1
        if self.cause is None:
            self.stop(Status.SUCCESS)
            yield self
            return
        self.current_child = self.catch
        yield from self.catch.tick()
        if self.catch.status == Status.RUNNING:
            self.feedback_message = f"catching: {self.cause}"
            self.status = Status.RUNNING
        else:
            self.feedback_message = self.cause if self.catch.status == Status.SUCCESS else (
                f"{self.cause}; the catch failed too: {failure_cause(self.catch)}")
            self.stop(Status.FAILURE)
        yield self


def failure_cause(node: py_trees.behaviour.Behaviour) -> str:
    """`name: feedback` of the failed leaf below `node` (the last failed child at each level)."""
    while True:
        failed = [c for c in getattr(node, "children", ()) if c.status == Status.FAILURE]
        if not failed:
            return f"{node.name}: {node.feedback_message}" if node.feedback_message else node.name
        node = failed[-1]


# -- decorators -----------------------------------------------------------------------------------------
@register_node("Retry", kind="decorator", params=[
    CHILD, Param("attempts", "integer", required=True, minimum=1, ref=False, doc="attempts in total")],
    doc="Re-runs a failed child up to `attempts` times in total.")
def retry(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.decorators.Retry(a.name, a.children[0], num_failures=a.literal("attempts"))


@register_node("Repeat", kind="decorator", params=[
    CHILD, Param("times", "integer", required=True, minimum=1, ref=False, doc="successful runs wanted")],
    doc="Runs a succeeding child `times` times; fails when it fails.")
def repeat(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.decorators.Repeat(a.name, a.children[0], num_success=a.literal("times"))


@register_node("Inverter", kind="decorator", params=[CHILD], doc="Success becomes failure and failure success.")
def inverter(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.decorators.Inverter(a.name, a.children[0])


@register_node("ForceSuccess", kind="decorator", params=[CHILD], doc="Failure becomes success.")
def force_success(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.decorators.FailureIsSuccess(a.name, a.children[0])


@register_node("ForceFailure", kind="decorator", params=[CHILD], doc="Success becomes failure.")
def force_failure(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.decorators.SuccessIsFailure(a.name, a.children[0])


@register_node("OneShot", kind="decorator", params=[CHILD],
               doc="Once the child has finished, returns that result without ticking it again.")
def one_shot(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.decorators.OneShot(a.name, a.children[0], policy=OneShotPolicy.ON_COMPLETION)


@register_node("Timeout", kind="decorator", params=[
    CHILD, Param("seconds", "number", required=True, minimum=0, maximum=MAX_SECONDS, doc="runner time allowed")])
class Timeout(NodeMixin, py_trees.decorators.Decorator):
    """Fails, halting the child, when the child runs longer than `seconds` of runner time; the runner
    interrupts a tick that blocks past the deadline (bt_runtime.core.deadline), and the Timeout then fails."""

    def __init__(self, a: NodeArgs):
        super().__init__(a.name, a.children[0])
        self.bind(a)
        self.deadline = 0.0
        self.expired = False

    def initialise(self) -> None:
        self.deadline = self.now() + float(self.p("seconds"))
        self.expired = False
        self.context.deadlines.set(self, self.deadline)

    def expire(self) -> None:
        """The runner interrupted a tick that ran past the deadline: fail at the next tick."""
        self.expired = True

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.expired and self.status == Status.RUNNING:  # the child is not ticked again: it blocked
            self.feedback_message = f"timed out after {self.p('seconds')} s (a tick blocked past the deadline)"
            self.stop(Status.FAILURE)
            yield self
            return
        yield from super().tick()

    def update(self) -> Status:
        if self.decorated.status == Status.RUNNING and self.now() >= self.deadline:
            self.feedback_message = f"timed out after {self.p('seconds')} s"
            return Status.FAILURE
        return self.decorated.status

    def terminate(self, new_status: Status) -> None:
        self.context.deadlines.clear(self)


@register_node("ForEach", kind="decorator", params=[
    CHILD, Param("items", "array", required=True, doc="a list, or a \"{key}\" holding one"),
    Param("as", "string", required=True, ref=False, names_entry="write",
          doc="the blackboard key set to each item in turn"),
    Param("until", "string", default="failure", choices=("failure", "success"), ref=False,
          doc="`failure`: every item, failing at the first failure; `success`: the first item the child succeeds "
              "for, failing when it fails for all")])
class ForEach(NodeMixin, py_trees.decorators.Decorator):
    """Runs the child once per item with `{as}` set to it, until it fails (`until: success`: succeeds)."""

    def __init__(self, a: NodeArgs):
        super().__init__(a.name, a.children[0])
        self.bind(a)
        self.items: list[Any] = []
        self.index = 0

    def initialise(self) -> None:
        self.items, self.index = list(self.p("items")), 0  # a list: p() checks it
        if self.items:
            self._select()

    def put(self, scope: Scope, index: int, item: Any) -> None:
        """Set `{as}` in `scope` to item `index` (from 0), its source this node and where the items came from."""
        items = self.args.params["items"]
        of = origin_of(items, scope) if items.refs() else "its items"
        scope.set(self.args.literal("as"), item, f"{self.writer()}, item {index + 1} of {of}")

    def _select(self) -> None:
        self.put(self.args.scope, self.index, self.items[self.index])
        self.feedback_message = f"item {self.index + 1} of {len(self.items)}"

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        # Decorator.tick always ticks the child; an empty list must not, so the tick is written out here.
        try:
            if self.status != Status.RUNNING:
                self.initialise()
        except GUARDED_ERRORS as exc:
            self.feedback_message = str(exc)
            self.stop(Status.FAILURE)
            yield self
            return
        if not self.items:
            self.feedback_message = "no items"
            self.stop(Status.FAILURE if self.args.literal("until") == "success" else Status.SUCCESS)
            yield self
            return
        yield from self.decorated.tick()
        status = self.update()
        if status != Status.RUNNING:
            self.stop(status)
        self.status = status
        yield self

    def update(self) -> Status:
        status = self.decorated.status
        go_on = Status.FAILURE if self.args.literal("until") == "success" else Status.SUCCESS
        if status != go_on:
            return status
        self.index += 1
        if self.index >= len(self.items):
            return go_on
        self._select()
        return Status.RUNNING


class SubTreeInstance(NodeMixin, py_trees.decorators.Decorator):
    """One instance of a named subtree: sets its port values when it starts, passes its root's status."""

    def __init__(self, a: NodeArgs, child: py_trees.behaviour.Behaviour, initial_ports: dict[str, tuple[Compiled, str]],
                 choices: dict[str, tuple[Any, ...]] | None = None):
        super().__init__(a.name, child)
        self.bind(a)
        # local key -> (compiled value, read in the caller's scope; where it is written: the source)
        self.initial_ports = initial_ports
        self.choices = choices or {}  # port -> the values it allows

    @property
    def outer_scope(self) -> Scope:
        """The caller's scope, which the loader gives every instance (`NodeArgs.outer_scope`)."""
        if self.args.outer_scope is None:
            raise TypeError(f"{self.args.location}: SubTree instance built without its caller's scope")
        return self.args.outer_scope

    def port_value(self, port: str, outer: Scope) -> tuple[Any, str]:
        """The value a port is set to when the instance starts, read in `outer`, and its source."""
        value, where = self.initial_ports[port]
        return value.get(outer), f"{where}, from {origin_of(value, outer)}" if value.refs() else where

    def port_problem(self, port: str, scope: Scope) -> str | None:
        """Why the port's value (in the instance's `scope`) is not one of its choices, or None."""
        problem = choice_problem(port, scope.get(port), self.choices[port])
        return problem and f"{self.args.location}: SubTree '{self.args.params['ref'].value}': port {problem}"

    def initialise(self) -> None:
        for port in self.initial_ports:
            self.args.scope.set(port, *self.port_value(port, self.outer_scope))
        for port in self.choices:
            if not self.args.scope.exists(port):
                continue  # an optional port nobody set: nodes reading it fail on the missing entry
            problem = self.port_problem(port, self.args.scope)
            if problem:
                raise NodeFailure(f"{problem}, read from {origin_of(Ref(port, ()), self.args.scope)}")

    def update(self) -> Status:
        return self.decorated.status


register_node("SubTree", kind="subtree", params=[
    Param("ref", "string", required=True, ref=False, doc="the name of the subtree"),
    Param("_autoremap", "boolean", default=False, ref=False,
          doc="bind each port not given to the caller's entry of the same name, where the caller has one"),
], doc="Instantiates a named subtree; its ports are further parameters (`port: \"{=}\"`: the caller's entry `port`).")(
    SubTreeInstance)


# -- leaves ---------------------------------------------------------------------------------------------
@register_node("Success", kind="action", doc="Succeeds at once.")
def success(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.behaviours.Success(a.name)


@register_node("Failure", kind="action", doc="Fails at once.")
def failure(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.behaviours.Failure(a.name)


@register_node("Running", kind="action", doc="Always running.")
def running(a: NodeArgs) -> py_trees.behaviour.Behaviour:
    return py_trees.behaviours.Running(a.name)


@register_node("Wait", kind="action", params=[
    Param("seconds", "number", required=True, minimum=0, maximum=MAX_SECONDS, doc="runner time to wait")])
class Wait(Leaf):
    """Running until `seconds` of runner time have passed, then success."""

    def initialise(self) -> None:
        self.end = self.now() + float(self.p("seconds"))

    def update(self) -> Status:
        remaining = self.end - self.now()
        if remaining <= 1e-9:
            return Status.SUCCESS
        self.feedback_message = f"{remaining:.2f} s left"
        return Status.RUNNING


@register_node("SetBlackboard", kind="action", params=[
    Param("key", "string", required=True, ref=False, names_entry="write",
          doc="the entry to write (`/key` for the root)"),
    Param("value", "any", required=True, doc="the value (a \"{key}\" copies another entry)")])
class SetBlackboard(Leaf):
    """Writes `value` to the entry `key`, then succeeds."""

    def update(self) -> Status:
        self.args.scope.set(self.args.literal("key"), self.p("value"), self.writer())
        return Status.SUCCESS


def _one_of_equals_exists(params: dict[str, Any]) -> list[str]:
    given = [k for k in ("equals", "exists") if k in params]
    return [] if len(given) == 1 else ["give exactly one of 'equals' and 'exists'"]


@register_node("CheckBlackboard", kind="condition", check=_one_of_equals_exists, params=[
    Param("key", "string", required=True, ref=False, names_entry="read", doc="the entry to check"),
    Param("equals", "any", doc="succeed when the entry equals this"),
    Param("exists", "boolean", ref=False, doc="succeed when the entry exists (true) or not (false)")])
class CheckBlackboard(Leaf):
    """Condition on a blackboard entry: success or failure, never running."""

    def update(self) -> Status:
        key = self.args.literal("key")
        present = self.args.scope.exists(key)
        if "equals" in self.args.given:
            ok = present and self.args.scope.get(key) == self.p("equals")
        else:
            ok = present == self.args.literal("exists")
        self.feedback_message = f"{key} {'matches' if ok else 'does not match'}"
        return Status.SUCCESS if ok else Status.FAILURE


@register_node("Log", kind="action", params=[
    Param("message", "any", required=True, doc="what to log; `{key}` inside the text is replaced by the entry"),
    Param("level", "string", default="info", choices=("debug", "info", "warning", "error"), ref=False,
          doc="logging level")])
class Log(Leaf):
    """Logs the message (logger `bt_runtime.tree`), shows it as feedback, succeeds."""

    def update(self) -> Status:
        message = str(self.p("message"))  # `{key}` inside the text was replaced when read
        log.log(getattr(logging, self.args.literal("level").upper()), message)
        self.feedback_message = message
        return Status.SUCCESS
