"""The terminal monitor within the terminal's height: the active path and the nodes near it stay, the
rest is folded into counted summary lines."""

from __future__ import annotations

import py_trees

from bt_runtime.core.blackboard import Blackboard
from bt_runtime.observe.monitor import render
from bt_runtime.observe.status import StatusRecorder, nodes_of
from bt_runtime.observe.treefold import fold


def big_snapshot(groups: int = 20, leaves: int = 10, entries: int = 30):
    """A 221-node tree whose one running node is the last leaf of the last group."""
    seqs = [py_trees.composites.Sequence(f"g{g}", memory=True, children=[
        py_trees.behaviours.Success(f"g{g}.{i}") for i in range(leaves)]) for g in range(groups - 1)]
    last = [py_trees.behaviours.Success(f"last.{i}") for i in range(leaves - 1)] + [py_trees.behaviours.Running("busy")]
    seqs.append(py_trees.composites.Sequence("last", memory=True, children=last))
    return snapshot_after_one_tick(py_trees.composites.Sequence("root", memory=True, children=seqs),
                                   Blackboard({f"k{i:02d}": i for i in range(entries)}))


def snapshot_after_one_tick(root, board):
    tree = py_trees.trees.BehaviourTree(root)
    tree.blackboard, recorder = board, StatusRecorder("big")
    recorder.start(tree)
    tree.tick()
    recorder.tick(tree, 1, 0.02)
    return recorder.snapshots[-1]


def test_a_big_tree_fits_the_height_with_the_running_path_shown():
    text = render({"big": big_snapshot()}, {"big": 0.1}, [], color=False, height=30)
    lines = text.splitlines()
    assert len(lines) <= 30
    assert any("● busy (Running)  RUNNING" in line for line in lines)
    assert any("✔ last.8 (Success)" in line for line in lines)  # the running node's siblings come first
    assert any(line.startswith("● root") for line in lines) and any("● last (Sequence)" in line for line in lines)
    folds = [line for line in lines if "… " in line and "nodes:" in line]
    assert folds and any("✔" in line for line in folds)  # the finished groups, folded and counted
    assert "    … " in text and "more entries" in text  # the blackboard shortened too


def test_fold_keeps_parents_and_counts_every_hidden_node():
    nodes = nodes_of(big_snapshot())
    drawn = fold(nodes, 25)
    assert len(drawn) <= 25
    shown = {n["id"] for n in drawn if "folded" not in n}
    assert all(n["parent"] is None or n["parent"] in shown for n in drawn)
    assert sum(n["folded"] for n in drawn if "folded" in n) + len(shown) == len(nodes)
    busy = next(n["id"] for n in nodes if n["name"] == "busy")
    assert busy in shown


def test_small_trees_and_frames_without_height_are_whole():
    nodes = nodes_of(big_snapshot(groups=2, leaves=2, entries=1))
    assert fold(nodes, 50) == nodes
    text = render({"big": big_snapshot()}, {"big": 0.1}, [], color=False)
    assert "… " not in text and len(text.splitlines()) > 221
