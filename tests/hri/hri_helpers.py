"""Shared helpers of the HRI tests: tree files, ticking on a stepped clock."""

from __future__ import annotations

import textwrap

from bt_runtime import Context, load_tree


def build(tmp_path, body: str, services: dict, clock):
    path = tmp_path / "tree.yaml"
    path.write_text("version: 1\n" + textwrap.dedent(body))
    return load_tree(path, context=Context(clock=clock, services=services))


def tick(tree, n: int = 1, period: float = 0.02):
    for _ in range(n):
        tree.tick()
        tree.context.clock.wait(period)
    return tree.root.status


def node(tree, name: str):
    return next(b for b in tree.root.iterate() if b.name == name)
