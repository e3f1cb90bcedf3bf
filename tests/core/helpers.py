"""Shared test helpers: write a tree file, build it and tick it on a stepped clock."""

from __future__ import annotations

import textwrap

import core_test_nodes
from py_trees.common import Status

from bt_runtime import Runner, load_tree

HEADER = "version: 1\nplugins: [core_test_nodes]\n"


def tree_file(tmp_path, body: str, name: str = "tree.yaml"):
    path = tmp_path / name
    path.write_text(HEADER + textwrap.dedent(body))
    return path


def build(tmp_path, body: str, **kwargs):
    core_test_nodes.EVENTS.clear()
    return load_tree(tree_file(tmp_path, body), **kwargs)


def tick(tree, n: int = 1, period: float = 0.02) -> Status:
    for _ in range(n):
        tree.tick()
        tree.context.clock.wait(period)
    return tree.root.status


def run(tree, rate: float = 50.0, time_limit: float = 30.0):
    return Runner(tree, rate=rate, time_limit=time_limit).run()


def events(kind: str | None = None, name: str | None = None) -> list[tuple]:
    return [e for e in core_test_nodes.EVENTS if (kind is None or e[0] == kind) and (name is None or e[1] == name)]
