"""Behaviour-tree task orchestration runtime: YAML task trees to py_trees, the runner and its tools."""

from .blackboard import Blackboard
from .registry import REGISTRY, Param, register_node

__all__ = ["Blackboard", "Param", "REGISTRY", "register_node"]
