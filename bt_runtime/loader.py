"""Building py_trees trees from checked tree files: `load_tree(path) -> py_trees.trees.BehaviourTree`."""

from __future__ import annotations

from itertools import count
from pathlib import Path
from typing import Any

import py_trees

from . import nodes  # noqa: F401  (registers the core node types)
from .blackboard import Blackboard, Ref, Scope, absolute, compile_value
from .context import Context
from .nodes.base import NodeArgs
from .nodes.core import SubTreeInstance
from .registry import REGISTRY, Registry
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

    def node(self, decl: NodeDecl, scope: Scope) -> py_trees.behaviour.Behaviour:
        if decl.type == SUBTREE_TYPE:
            behaviour = self.subtree(decl, scope)
        else:
            children = [self.node(child, scope) for child in decl.children]
            behaviour = decl.spec.factory(self.args(decl, scope, children))
        behaviour.node_type = decl.type
        behaviour.location = str(decl.mark)
        behaviour.yaml_params = {**decl.params, **decl.args}
        return behaviour

    def args(self, decl: NodeDecl, scope: Scope, children, outer: Scope | None = None) -> NodeArgs:
        params = {}
        for name, param in decl.spec.params.items():
            if param.type in ("node", "nodes"):
                continue
            value = decl.params.get(name, param.default if param.has_default else None)
            params[name] = compile_value(value)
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
        return SubTreeInstance(self.args(decl, inner, [child], outer), child, initial)


__all__ = ["load_tree", "build_tree"]
