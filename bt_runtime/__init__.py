"""Behaviour-tree task orchestration runtime: YAML task trees to py_trees, the runner and its tools."""

from .blackboard import Blackboard
from .clock import SteppedClock, WallClock
from .context import Context
from .errors import TreeError, UserError
from .loader import build_tree, load_tree
from .nodes.base import Leaf, NodeFailure
from .registry import REGISTRY, Param, register_node
from .runner import Runner
from .treefile import read_tree

__all__ = ["Blackboard", "Context", "Leaf", "NodeFailure", "Param", "REGISTRY", "Runner", "SteppedClock",
           "TreeError", "UserError", "WallClock", "build_tree", "load_tree", "read_tree", "register_node"]
