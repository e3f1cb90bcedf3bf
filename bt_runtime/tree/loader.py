"""Building py_trees trees from checked tree files: `load_tree(path) -> py_trees.trees.BehaviourTree`.

Building also checks the blackboard's initial entries (the file's `blackboard:` defaults and the
overrides, `--set`) against the tree: every value a parameter reads through a reference, known before the
run, must fit the parameter's spec as a literal must; every number must be finite; an override must name
an entry of the tree: one it (or an included file) declares, or one that a node reads or writes or its
`expect:` reads, at the root (inside a subtree instance only through its ports). Keys local to an
instance are not the tree's: `--set` sets root entries."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import partial
from itertools import count
from pathlib import Path
from typing import Any

import py_trees

from .. import nodes  # noqa: F401  (registers the core node types)
from ..core.blackboard import (
    Blackboard,
    Compiled,
    Literal,
    MissingEntry,
    Overrides,
    Ref,
    Scope,
    absolute,
    compile_value,
    origin_of,
)
from ..core.context import Context, missing
from ..core.poses import PLACE, Places, PoseValue, UnknownPlace, resolve
from ..core.registry import CHILD_TYPES, REGISTRY, Param, Registry, did_you_mean
from ..core.validate import case_text, non_finite, value_problem
from ..nodes.base import NodeArgs, set_tags
from ..nodes.core import ForEach, SubTreeInstance, Switch
from ..util.errors import TreeError
from .treefile import SUBTREE_TYPE, NodeDecl, TreeDoc, read_tree

_Step = py_trees.behaviour.Behaviour | Callable[[], object]  # what the check before the run walks

# Nodes the check before the run visits at most: a ForEach's child is walked once per item only while the
# walk is below this (a list of a million items, or nested ForEach over long lists, would take minutes);
# past it, what the items give is checked when it is read, as for an entry a node writes.
WALK_BUDGET = 50_000


class LoadedTree(py_trees.trees.BehaviourTree):
    """A py_trees tree built from a tree file, with what it was built from and runs with."""

    blackboard: Blackboard
    context: Context
    doc: TreeDoc
    name: str

    def __init__(self, root: py_trees.behaviour.Behaviour, blackboard: Blackboard, context: Context, doc: TreeDoc):
        super().__init__(root)
        self.blackboard, self.context, self.doc, self.name = blackboard, context, doc, doc.name

    def tick(self, pre_tick_handler: Callable[[py_trees.trees.BehaviourTree], None] | None = None,
             post_tick_handler: Callable[[py_trees.trees.BehaviourTree], None] | None = None) -> None:
        """py_trees' tick; without visitors (the runtime adds none) it skips py_trees' walk of every node for
        them after the tick, 0.25 to 0.35 ms a tick on prepare_mixture_hrc's 658 nodes (bench/tick.py gives the ratio)."""
        if self.visitors:
            super().tick(pre_tick_handler, post_tick_handler)
            return
        for handler in [pre_tick_handler, *self.pre_tick_handlers]:
            if handler is not None:
                handler(self)
        for _ in self.root.tick():
            pass
        for handler in [*self.post_tick_handlers, post_tick_handler]:
            if handler is not None:
                handler(self)
        self.count += 1


def load_tree(path: str | Path, blackboard: Blackboard | dict[str, Any] | None = None,
              context: Context | None = None, registry: Registry = REGISTRY) -> LoadedTree:
    """Read, check and build a tree file.

    `blackboard` is a Blackboard to use, or a mapping of entries overriding the file's `blackboard:` (an
    `Overrides` says where each came from). The tree carries `tree.blackboard`, `tree.context`, `tree.doc`
    and `tree.name`; every behaviour carries `node_type` (the YAML type), `location` (FILE:LINE:COLUMN)
    and `yaml_params`. Raises TreeError, also for what `check_entries` refuses.
    """
    return build_tree(read_tree(path, registry), blackboard, context)


def build_tree(doc: TreeDoc, blackboard: Blackboard | dict[str, Any] | None = None,
               context: Context | None = None) -> LoadedTree:
    """Build a checked TreeDoc (see `load_tree`)."""
    board = blackboard if isinstance(blackboard, Blackboard) else Blackboard()
    overrides = blackboard if isinstance(blackboard, dict) else {}
    ctx = context or Context()
    if doc.root is None:
        raise TreeError([f"{doc.path}: a library of subtrees without a root is not a tree to run"])
    builder = _Builder(doc, ctx)
    root = builder.node(doc.root, Scope(board))
    entries = _Entries(doc, builder.args_of)
    problems = entries.set_initial(board, doc, overrides)
    problems += entries.check(board, root)
    if problems:
        raise TreeError(problems)
    return LoadedTree(root, board, ctx, doc)


def check_entries(doc: TreeDoc, overrides: Overrides | dict[str, Any]) -> None:
    """Refuse, before a backend starts, what `build_tree` refuses about the blackboard (see the module
    docstring): raises TreeError listing every problem. It builds the tree without a backend (a few ms)."""
    build_tree(doc, overrides)


def _inputs(args: NodeArgs) -> Iterator[tuple[Param, Compiled]]:
    """(parameter, compiled value) of a node's inputs that read the blackboard through references."""
    for name, value in args.params.items():
        param = args.spec.params[name]
        if param.direction == "in" and not param.names_entry and value.refs():
            yield param, value


class _Entries:
    """The blackboard entries of a built tree: the keys its nodes write, the root keys it names anywhere
    (`tree_keys`); setting the initial entries with their sources, and checking them."""

    def __init__(self, doc: TreeDoc, args_of: dict[py_trees.behaviour.Behaviour, NodeArgs]):
        self.args_of = args_of
        self.writers: dict[str, list[py_trees.behaviour.Behaviour]] = {}  # key -> the nodes that write it
        self.where: dict[str, str] = {}  # initial entry -> where it was given (FILE:LINE:COLUMN, "--set t")
        named = {absolute(k) for k in doc.blackboard}
        for node, args in args_of.items():
            for name, value in args.params.items():
                param = args.spec.params[name]
                if param.names_entry:  # a plain name (given: a string, checked when the file was read)
                    keys = [args.scope.key(value.value)] if isinstance(getattr(value, "value", None), str) else []
                else:
                    keys = [args.scope.key(ref.name) for ref in value.refs()]
                if param.direction == "out" or param.names_entry == "write":
                    for key in keys:
                        self.writers.setdefault(key, []).append(node)
                named.update(keys)
            if isinstance(node, SubTreeInstance):  # its bound ports, and what its other ports read outside
                named.update(args.scope.bindings.values())
                named.update(node.outer_scope.key(ref.name) for value, _ in node.initial_ports.values()
                             for ref in value.refs())
        for expectation in doc.expect or ():
            bound = expectation.each[1] if expectation.each else None
            values = [expectation.args, *([expectation.each[0]] if expectation.each else [])]
            named.update(absolute(ref.name) for ref in compile_value(values).refs() if ref.name != bound)
        self.tree_keys = {key for key in named if "/" not in key[1:]}

    def set_initial(self, board: Blackboard, doc: TreeDoc, overrides: dict[str, Any]) -> list[str]:
        """Set the file's defaults and the overrides on `board`, each with its source; the problems: an
        override of a key that is not the tree's (a preset's is left out instead)."""
        origins = getattr(overrides, "origins", {})
        optional: set[str] = getattr(overrides, "optional", set())
        sources: dict[str, str] = {}
        for key, mark in doc.blackboard_marks.items():
            self.where[absolute(key)] = mark
            sources[absolute(key)] = f"the tree's blackboard default at {mark}"
        problems = []
        for key in overrides:
            origin = self.where[absolute(key)] = origins.get(key, f"the override '{key}'")
            sources[absolute(key)] = f"set by {origin}"
            if absolute(key) not in self.tree_keys and key not in optional:
                names = sorted(k[1:] for k in self.tree_keys)
                problems.append(f"{origin}: {doc.path} has no blackboard entry '{key}'{did_you_mean(key, names)}")
        for key, value in {**doc.blackboard, **overrides}.items():
            if absolute(key) in self.tree_keys or key not in optional:
                board.set(absolute(key), value, sources.get(absolute(key), ""))
        return problems

    def check(self, board: Blackboard, root: py_trees.behaviour.Behaviour) -> list[str]:
        """What the initial entries give the parameters and subtree ports that read them before any node
        has written them, checked as a node checks what it reads (`_Start`); and every number in them,
        finite (an entry a reported problem names is not reported again)."""
        start = _Start(board, self.writers, self.args_of)
        start.walk(root)
        for key, value in board.items():
            bad = non_finite(value)
            if bad is not None and key not in start.reported:
                at = f" at {bad[0]}" if bad[0] else ""
                start.problems.append(f"{self.where.get(key, key)}: blackboard entry '{key[1:]}' holds {bad[1]}{at}: "
                                      "numbers must be finite")
        return list(dict.fromkeys(start.problems))  # a ForEach walks the same nodes once per item


class _Start:
    """A walk of a built tree as it would start, on a copy of its board: a subtree instance sets its ports
    before its nodes read them, a ForEach runs its child once per item, a Switch whose value is known runs
    only the case it routes to. An entry a node writes is not known before the run (`dynamic`), nor what
    is read from it, but for a ForEach's item while it walks its child, when only ForEach nodes write it
    (one writes its `as` only while its own child runs)."""

    def __init__(self, board: Blackboard, writers: dict[str, list[py_trees.behaviour.Behaviour]],
                 args_of: dict[py_trees.behaviour.Behaviour, NodeArgs]):
        self.board, self.writers, self.args_of = board.copy(), writers, args_of
        self.dynamic = set(writers)
        self.derived: dict[str, set[str]] = {}  # a port set from other entries -> their keys
        self.problems: list[str] = []
        self.reported: set[str] = set()  # the keys the problems name, and those their values came from
        self.visits = 0

    def known(self, value: Compiled, scope: Scope) -> bool:
        return all(scope.key(r.name) not in self.dynamic and scope.exists(r.name) for r in value.refs())

    def report(self, message: str, value: Compiled, scope: Scope) -> None:
        self.problems.append(f"{message}, read from {origin_of(value, scope)}")
        keys = [scope.key(r.name) for r in value.refs()]
        while keys:
            key = keys.pop()
            if key not in self.reported:
                self.reported.add(key)
                keys += self.derived.get(key, ())

    def walk(self, root: py_trees.behaviour.Behaviour) -> None:
        stack: list[_Step] = [root]  # nodes to visit, and steps (callables) between them
        while stack:
            node = stack.pop()
            if not isinstance(node, py_trees.behaviour.Behaviour):
                node()
                continue
            self.visits += 1
            args = self.args_of.get(node)
            children: list[_Step] = list(node.children)
            if args is not None:
                children = self.visit(node, args, args.scope.on(self.board), children)
            stack.extend(reversed(children))

    def visit(self, node: py_trees.behaviour.Behaviour, args: NodeArgs, scope: Scope,
              children: list[_Step]) -> list[_Step]:
        """Check what the node reads; what runs below it: children, and steps between them."""
        if isinstance(node, SubTreeInstance) and not self.start(node, scope, node.outer_scope.on(self.board)):
            return []  # the instance fails when it starts: its nodes never run
        for param, value in _inputs(args):
            if self.known(value, scope):
                try:
                    problem = value_problem(param, value.get(scope))
                except UnknownPlace:
                    problem = None   # checked without a backend: the cell's places are not known yet
                except MissingEntry as exc:
                    problem = str(exc)
                if problem:
                    self.report(f"{args.location}: {args.spec.type}: {problem}", value, scope)
        try:
            if isinstance(node, Switch) and self.known(args.params["variable"], scope):
                routed = node.cases.get(case_text(args.params["variable"].get(scope)), node.default)
                return [routed] if routed is not None else []
            if isinstance(node, ForEach) and self.known(args.params["items"], scope):
                return self.items(node, scope, args.params["items"].get(scope), children)
        except MissingEntry:
            pass
        return children

    def items(self, node: ForEach, scope: Scope, items: Any, children: list[_Step]) -> list[_Step]:
        key = scope.key(node.args.literal("as"))
        if (not isinstance(items, list) or not all(isinstance(w, ForEach) for w in self.writers[key])
                or self.visits + len(items) * len(list(node.iterate())) > WALK_BUDGET):
            return children  # not a list: the ForEach fails (reported above); `as` written by other nodes too
        self.dynamic.discard(key)
        steps: list[_Step] = []
        for i, item in enumerate(items):
            steps += [partial(node.put, scope, i, item), *children]
        return [*steps, lambda: self.dynamic.add(key)]

    def start(self, instance: SubTreeInstance, scope: Scope, outer: Scope) -> bool:
        """Set the instance's ports as it sets them when it starts; False when it would fail then."""
        for port, (value, _) in instance.initial_ports.items():
            key = scope.key(port)
            try:
                if self.known(value, outer):
                    self.board.set(key, *instance.port_value(port, outer))
                    self.derived[key] = {outer.key(r.name) for r in value.refs()}
                    continue
            except MissingEntry as exc:  # `{cfg.x}` without an x
                self.report(f"{instance.args.location}: SubTree '{instance.args.params['ref'].value}': port "
                            f"'{port}': {exc}", value, outer)
                return False
            self.dynamic.add(key)
        for port in instance.choices:
            ref = Ref(port, ())
            problem = self.known(ref, scope) and instance.port_problem(port, scope)
            if problem:
                self.report(problem, ref, scope)
                return False
        return True


class _Builder:
    def __init__(self, doc: TreeDoc, context: Context):
        self.doc = doc
        self.context = context
        self.instances = count(1)
        self.poses = self._placed({name: pose.value for name, pose in doc.poses.items()})
        self.args_of: dict[py_trees.behaviour.Behaviour, NodeArgs] = {}  # of every node built

    def _placed(self, poses: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        """`poses` with each `{place: NAME}` entry the pose the backend's service "places" gives it. Without
        that service, a backend with a robot is refused (the tree would move to a place nobody named); with
        no backend (a check before one starts) the entries stay, and reading one says why."""
        wanted = {name: pose[PLACE] for name, pose in poses.items() if PLACE in pose}
        if not wanted:
            return poses
        places: Places | None = self.context.services.get("places")
        problems = []
        for name, place in wanted.items():
            mark = self.doc.poses[name].mark
            if places is None:
                if "robot" in self.context.services:
                    problems.append(f"{mark}: pose '{name}' is the cell's place '{place}', and "
                                    + missing("places", self.context.services)
                                    + ": give the cell's places with --places FILE")
            elif (pose := places.place(place)) is None:
                problems.append(f"{mark}: pose '{name}': the cell has no place '{place}'"
                                f"{did_you_mean(place, places.names())} (it has: {', '.join(places.names()) or 'none'})")
            else:
                poses[name] = pose
        if problems:
            raise TreeError(problems)
        return poses

    def node(self, decl: NodeDecl, scope: Scope) -> py_trees.behaviour.Behaviour:
        if decl.type == SUBTREE_TYPE:
            behaviour = self.subtree(decl, scope)
        else:
            built = {id(child): self.node(child, scope) for child in decl.children}
            args = self.args(decl, scope, list(built.values()))
            args.branches = {name: _map(branch, lambda child: built[id(child)]) for name, branch in decl.branches.items()}
            behaviour = decl.spec.factory(args)
            self.args_of[behaviour] = args
        set_tags(behaviour, decl.type, str(decl.mark), {**decl.params, **decl.args,  # and a Switch's case labels
                 **{k: list(v) for k, v in decl.branches.items() if isinstance(v, dict)}})
        return behaviour

    def args(self, decl: NodeDecl, scope: Scope, children: list[py_trees.behaviour.Behaviour],
             outer: Scope | None = None) -> NodeArgs:
        params = {}
        for name, param in decl.spec.params.items():
            if param.type in CHILD_TYPES:
                continue
            value = decl.params.get(name, param.default if param.has_default else None)
            params[name] = self.pose(value) if param.type == "pose" and param.direction == "in" else compile_value(value)
        return NodeArgs(decl.spec, decl.name, params, scope, self.context, str(decl.mark), children,
                        frozenset(decl.params), outer)

    def subtree(self, decl: NodeDecl, outer: Scope) -> py_trees.behaviour.Behaviour:
        """An instance: its own key prefix; ports bound to `{outer}` entries alias them, others are set
        when the instance starts (literal arguments, references with a path, defaults)."""
        definition = self.doc.subtrees[decl.params["ref"]]
        prefix = f"{outer.prefix}{definition.name}#{next(self.instances)}/"
        bindings: dict[str, str] = {}
        initial: dict[str, tuple[Any, str]] = {}
        for port in definition.ports.values():
            if port.name in decl.args:
                value = compile_value(decl.args[port.name])
                if isinstance(value, Ref) and not value.path:
                    bindings[port.name] = outer.key(value.name)
                    continue
                initial[port.name] = (value, f"passed to port '{port.name}' of SubTree '{definition.name}' at {decl.mark}")
            elif port.default is not None:
                initial[port.name] = (compile_value(port.default), f"the default of port '{port.name}' of subtree "
                                                                   f"'{definition.name}' at {port.mark}")
        inner = outer.child(prefix, bindings)
        child = self.node(definition.checked_root, inner)
        choices = {port.name: port.choices for port in definition.ports.values() if port.choices}
        instance = SubTreeInstance(self.args(decl, inner, [child], outer), child, initial, choices)
        self.args_of[instance] = instance.args
        return instance

    def pose(self, value: Any) -> Literal | PoseValue:
        """A pose parameter: names and `rpy_deg` resolved now, or when a `{key}` is read."""
        compiled = compile_value(value)
        unnamed_place = isinstance(value, str) and PLACE in self.poses.get(value, {})  # no backend: read when used
        if isinstance(compiled, Literal) and not unnamed_place:
            return Literal(None if value is None else resolve(value, self.poses))
        return PoseValue(compiled, self.poses)


def _map(branch: Any, f: Callable[[NodeDecl], py_trees.behaviour.Behaviour]) -> Any:
    """A `NodeDecl.branches` value (a node, list or mapping of nodes) with `f` applied to each node."""
    if isinstance(branch, dict):
        return {label: f(node) for label, node in branch.items()}
    return [f(node) for node in branch] if isinstance(branch, list) else f(branch)


__all__ = ["load_tree", "build_tree"]
