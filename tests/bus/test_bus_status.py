"""Status snapshots: on change only, what a node and the blackboard look like, tick statistics."""

from __future__ import annotations

import numpy as np
import py_trees
from py_trees.common import Status

from bt_runtime.bus import messages
from bt_runtime.bus.session import LocalBus
from bt_runtime.core.blackboard import Blackboard
from bt_runtime.observe.status import MAX_ENTRY_CHARS, StatusPublisher, StatusRecorder, nodes_of


class Counter(py_trees.behaviour.Behaviour):
    """Running for `n` ticks, feedback changing every `every` ticks, then success."""

    def __init__(self, name, n, every=1):
        super().__init__(name)
        self.n, self.every, self.count = n, every, 0
        self.node_type = "Count"

    def update(self):
        self.count += 1
        self.feedback_message = f"step {self.count // self.every}"
        return Status.SUCCESS if self.count >= self.n else Status.RUNNING


def run(tree, observer, ticks):
    observer.start(tree, None)
    for i in range(1, ticks + 1):
        tree.tick()
        observer.tick(tree, i, 0.1 * i)
        if tree.root.status != Status.RUNNING:
            break
    observer.stop(tree, tree.root.status)


def make_tree(n=6, every=3, board=None):
    counter = Counter("count", n, every)
    root = py_trees.composites.Sequence("main", memory=True, children=[counter, py_trees.behaviours.Success("end")])
    tree = py_trees.trees.BehaviourTree(root)
    tree.blackboard = board or Blackboard({"object": "red_cube"})
    return tree


def test_snapshots_only_on_change():
    recorder = StatusRecorder("t", keepalive=60)
    run(make_tree(n=6, every=3), recorder, 10)
    feedback = [s["feedback"].get("1") for s in recorder.snapshots]
    # start, then ticks 1..6 (feedback step 0,0,1,1,1,2 -> changes at 1, 3, 6), then the final one
    assert feedback == [None, "step 0", "step 1", "step 2", "step 2"]
    assert [s["tick"] for s in recorder.snapshots] == [0, 1, 3, 6, 6]
    assert recorder.snapshots[-1]["done"] and recorder.snapshots[-1]["root"] == "SUCCESS"
    assert [s["seq"] for s in recorder.snapshots] == list(range(5))


def test_snapshot_content():
    recorder = StatusRecorder("pick & place", keepalive=60)
    tree = make_tree()
    run(tree, recorder, 2)
    snap = recorder.snapshots[-1]
    assert messages.validate(snap) is snap
    nodes = nodes_of(snap)
    assert [(n["path"], n["type"], n["depth"], n["status"]) for n in nodes] == [
        ("main", "Sequence", 0, "RUNNING"), ("main/count", "Count", 1, "RUNNING"), ("main/end", "Success", 1, "INVALID")]
    assert nodes[1]["feedback"] == "step 0" and nodes[1]["parent"] == 0
    assert snap["blackboard"] == {"/object": "red_cube"}
    assert snap["stats"]["ticks"] == 2 and snap["stats"]["rate_hz"] == 10.0 and snap["stats"]["max_ms"] > 0


def test_blackboard_changes_trigger_a_snapshot_and_big_values_are_summarised():
    board = Blackboard({"object": "red_cube"})
    recorder = StatusRecorder("t", keepalive=60)
    tree = make_tree(n=50, every=100, board=board)  # feedback constant: only the board changes
    recorder.start(tree)
    tree.tick()
    recorder.tick(tree, 1, 0.1)
    count = len(recorder.snapshots)
    tree.tick()
    recorder.tick(tree, 2, 0.2)
    assert len(recorder.snapshots) == count  # nothing changed
    board.set("/trajectory", np.zeros((1000, 3)))
    board.set("/pose", np.array([0.1, 0.2, 0.3]))
    tree.tick()
    recorder.tick(tree, 3, 0.3)
    snap = recorder.snapshots[-1]
    assert len(recorder.snapshots) == count + 1
    assert snap["blackboard"]["/pose"] == [0.1, 0.2, 0.3]
    assert snap["blackboard"]["/trajectory"].startswith("<ndarray shape (1000, 3), ")
    assert len(messages.dumps(snap["blackboard"])) < 3 * MAX_ENTRY_CHARS
    board.unset("/pose")
    board.set("/object", "blue_cube")
    tree.tick()
    recorder.tick(tree, 4, 0.4)
    assert "/pose" not in recorder.snapshots[-1]["blackboard"]
    assert recorder.snapshots[-1]["blackboard"]["/object"] == "blue_cube"


def test_keepalive_refreshes_statistics_without_changes():
    recorder = StatusRecorder("t", keepalive=0.0)
    run(make_tree(n=5, every=100), recorder, 5)
    assert [s["tick"] for s in recorder.snapshots] == [0, 1, 2, 3, 4, 5, 5]


def test_publisher_answers_late_monitors_with_the_latest_snapshot():
    bus = LocalBus()
    seen: list[dict] = []
    bus.subscribe(bus.keys.all_status, seen.append, kind="status")
    publisher = StatusPublisher(bus, "pick & place")
    assert publisher.key == "cobot/xarm6/bt/pick_place/status"
    tree = make_tree()
    publisher.start(tree)
    tree.tick()
    publisher.tick(tree, 1, 0.1)
    assert [s["tree"] for s in seen] == ["pick & place", "pick & place"]
    latest = bus.query(bus.keys.all_status, kind="status", every=True)
    assert latest == [seen[-1]]
