"""Ticking a tree: the runner and the debugger (breakpoints, stepping, subtree reloads)."""
