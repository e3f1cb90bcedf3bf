"""A subtree swapped in while the tree runs (the debugger's reload) is in the flight log and the MCAP
recording as a new node table, and replay reads the run with the nodes of each moment."""

from __future__ import annotations

import json

import pytest
from py_trees.common import Status

from bt_runtime import load_tree
from bt_runtime.observe.mcap_recorder import McapRecorder
from bt_runtime.observe.recorder import FlightRecorder
from bt_runtime.observe.replay import read_log, state_text, timeline
from bt_runtime.run.runner import Runner
from bt_runtime.util.errors import UserError
from bt_runtime.web.replay import snapshots_from_log

TREE = """\
version: 2
name: job
root:
  Sequence:
    name: job
    children:
      - Wait: {{name: {first}, seconds: 0.1}}
      - Wait: {{name: {second}, seconds: 0.1}}
"""


def tree(tmp_path, first="old_a", second="old_b", name="t.yaml", context=None):
    path = tmp_path / name
    path.write_text(TREE.format(first=first, second=second))
    return load_tree(path, context=context)


class Swap:
    """At tick 1, while the first Wait runs, the second (not yet started) is replaced by a node of another
    name, in place, as the debugger swaps a reloaded subtree instance in; the runner tells its observers."""

    def __init__(self, new):
        self.new, self.runner = new, None

    def start(self, tree, context):
        pass

    def tick(self, tree, tick_count, now):
        if tick_count == 1:
            children = self.runner.tree.root.children
            children[1] = self.new
            self.new.parent = self.runner.tree.root
            self.runner.tree_changed()

    def stop(self, tree, status):
        pass


@pytest.mark.parametrize("kind", ["jsonl", "mcap"])
def test_a_swapped_in_subtree_is_recorded_and_replayed_with_its_own_nodes(tmp_path, kind):
    old = tree(tmp_path)
    new = tree(tmp_path, "new_a", "new_b", "n.yaml", context=old.context).root.children[1]   # on the run's clock
    path = tmp_path / f"run.{kind}"
    swap = Swap(new)
    recorder = FlightRecorder(path) if kind == "jsonl" else McapRecorder(path)
    swap.runner = Runner(old, rate=20, time_limit=5, observers=[recorder, swap])   # swapped after tick 1, as between ticks
    assert swap.runner.run().status == Status.SUCCESS
    log = read_log(path)
    assert [ev["tick"] for ev in log.events if ev["ev"] == "nodes"] == [1]
    assert [n["name"] for n in log.nodes] == ["job", "old_a", "old_b"]
    assert [n["name"] for n in log.nodes_at(0)] == ["job", "old_a", "old_b"]
    assert [n["name"] for n in log.nodes_at(1)] == ["job", "old_a", "new_b"]
    assert "old_b" in state_text(log, 0) and "new_b" in state_text(log, log.last_tick)
    assert "● Wait \"old_a\" seconds=0.1  -- 0.10 s left" in state_text(log, 1)   # status and feedback carried over
    lines = timeline(log)
    assert "a subtree reloaded: the tree has 3 nodes" in lines
    assert "job/new_b: RUNNING -> SUCCESS" in lines and "old_b" not in lines
    snapshots = snapshots_from_log(log)
    assert snapshots[0]["run"] != snapshots[-1]["run"]
    assert [n["name"] for n in snapshots[-1]["nodes"]] == ["job", "old_a", "new_b"]
    assert snapshots[-1]["status"] == ["SUCCESS"] * 3


def test_a_nodes_record_that_does_not_fit_its_table_is_refused_with_its_line(tmp_path):
    path = tmp_path / "run.jsonl"
    Runner(tree(tmp_path), rate=20, observers=[FlightRecorder(path)]).run()
    lines = path.read_text().splitlines()
    start = json.loads(lines[0])
    bad = {"ev": "nodes", "tick": 1, "t": 0.05, "nodes": start["nodes"], "status": ["RUNNING"], "feedback": [""]}
    path.write_text("\n".join([lines[0], json.dumps(bad), *lines[1:]]) + "\n")
    with pytest.raises(UserError, match=r"run.jsonl:2: a nodes record needs a status .* for each of its 3 nodes"):
        read_log(path)
