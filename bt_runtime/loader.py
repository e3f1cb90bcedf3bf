"""Building py_trees trees from checked tree files: `load_tree(path) -> py_trees.trees.BehaviourTree`."""

from __future__ import annotations

from itertools import count
from pathlib import Path
from typing import Any

import py_trees

from . import nodes  # noqa: F401  (registers the core node types)
from .blackboard import Blackboard, Literal, Ref, Scope, absolute, compile_value
from .context import Context
from .nodes.base import NodeArgs
from .nodes.core import SubTreeInstance
from .poses import PoseValue, resolve
from .registry import CHILD_TYPES, REGISTRY, Registry
from .treefile import SUBTREE_TYPE, NodeDecl, TreeDoc, read_tree


def load_tree(path: str | Path, blackboard: Blackboard | dict[str, Any] | None = None,
              context: Context | None = None, registry: Registry = REGISTRY) -> py_trees.trees.BehaviourTree:
    """Read, check and build a tree file.

    `blackboard` is a Blackboard to use, or a mapping of entries overriding the file's `blackboard:`.
    The tree carries `tree.blackboard`, `tree.context`, `tree.doc` and `tree.name`; every behaviour
    carries `node_type` (the YAML type), `location` (FILE:LINE:COLUMN) and `yaml_params`. Raises TreeError.
    """
    return build_tree(read_tree(path, registry), blackboard, context)


def build_tree(doc: TreeDoc, blackboard: Blackboard | dict[str, Any] | None = None,
               context: Context | None = None) -> py_trees.trees.BehaviourTree:
    """Build a checked TreeDoc (see `load_tree`)."""
    board = blackboard if isinstance(blackboard, Blackboard) else Blackboard()
    overrides = blackboard if isinstance(blackboard, dict) else {}
    for key, value in {**doc.blackboard, **overrides}.items():
        board.set(absolute(key), value)
    ctx = context or Context()
    root = _Builder(doc, ctx).node(doc.root, Scope(board))
    tree = py_trees.trees.BehaviourTree(root)
    tree.blackboard, tree.context, tree.doc, tree.name = board, ctx, doc, doc.name
    return tree


class _Builder:
    def __init__(self, doc: TreeDoc, context: Context):
        self.doc = doc
        self.context = context
        self.instances = count(1)
        self.poses = {name: pose.value for name, pose in doc.poses.items()}

    def node(self, decl: NodeDecl, scope: Scope) -> py_trees.behaviour.Behaviour:
        if decl.type == SUBTREE_TYPE:
            behaviour = self.subtree(decl, scope)
        else:
            built = {id(child): self.node(child, scope) for child in decl.children}
            args = self.args(decl, scope, list(built.values()))
            args.branches = {name: _map(branch, lambda child: built[id(child)]) for name, branch in decl.branches.items()}
            behaviour = decl.spec.factory(args)
        behaviour.node_type = decl.type
        behaviour.location = str(decl.mark)
        behaviour.yaml_params = {**decl.params, **decl.args,  # and a Switch's case labels
                                 **{k: list(v) for k, v in decl.branches.items() if isinstance(v, dict)}}
        return behaviour

    def args(self, decl: NodeDecl, scope: Scope, children, outer: Scope | None = None) -> NodeArgs:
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
        initial: dict[str, Any] = {}
        for port in definition.ports.values():
            if port.name in decl.args:
                value = compile_value(decl.args[port.name])
                if isinstance(value, Ref) and not value.path:
                    bindings[port.name] = outer.key(value.name)
                    continue
                initial[port.name] = value
            elif port.default is not None:
                initial[port.name] = compile_value(port.default)
        inner = outer.child(prefix, bindings)
        child = self.node(definition.root, inner)
        choices = {port.name: port.choices for port in definition.ports.values() if port.choices}
        return SubTreeInstance(self.args(decl, inner, [child], outer), child, initial, choices)

    def pose(self, value: Any):
        """A pose parameter: names and `rpy_deg` resolved now, or when a `{key}` is read."""
        compiled = compile_value(value)
        if isinstance(compiled, Literal):
            return Literal(None if value is None else resolve(value, self.poses))
        return PoseValue(compiled, self.poses)


def _map(branch, f):
    """A `NodeDecl.branches` value (a node, list or mapping of nodes) with `f` applied to each node."""
    if isinstance(branch, dict):
        return {label: f(node) for label, node in branch.items()}
    return [f(node) for node in branch] if isinstance(branch, list) else f(branch)


__all__ = ["load_tree", "build_tree"]
