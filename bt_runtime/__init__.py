"""Behaviour-tree task orchestration runtime: YAML task trees to py_trees, the runner and its tools."""

from .core.blackboard import Blackboard
from .core.clock import SteppedClock, WallClock
from .core.context import Context
from .core.registry import REGISTRY, Param, register_node
from .nodes.base import Leaf, NodeFailure
from .run.runner import Runner
from .tree.loader import build_tree, load_tree
from .tree.treefile import read_tree
from .util.errors import TreeError, UserError

__all__ = ["Blackboard", "Context", "Leaf", "NodeFailure", "Param", "REGISTRY", "Runner", "SteppedClock",
           "TreeError", "UserError", "WallClock", "build_tree", "load_tree", "read_tree", "register_node"]
