"""The terminal monitor: drawing a snapshot, and the watcher following trees and human requests."""

from __future__ import annotations

import io

import py_trees

from bt_runtime.bus import messages
from bt_runtime.bus.session import LocalBus
from bt_runtime.core.blackboard import Blackboard
from bt_runtime.observe.monitor import TreeWatcher, all_done, render, run_monitor
from bt_runtime.observe.status import StatusPublisher, StatusRecorder


def snapshot():
    inner = py_trees.composites.Sequence("inner", memory=True, children=[
        py_trees.behaviours.Success("a"), py_trees.behaviours.Running("b")])
    root = py_trees.composites.Sequence("root", memory=True, children=[inner, py_trees.behaviours.Success("c")])
    tree = py_trees.trees.BehaviourTree(root)
    tree.blackboard = Blackboard({"object": "red_cube", "long": "x" * 300})
    recorder = StatusRecorder("demo")
    recorder.start(tree)
    tree.tick()
    recorder.tick(tree, 1, 0.02)
    return recorder.snapshots[-1]


def test_render_draws_a_unicode_tree_with_status_feedback_and_blackboard():
    text = render({"demo": snapshot()}, {"demo": 0.1}, [messages.hri_request("q1", "Uncork?")], color=False)
    lines = text.splitlines()
    assert lines[0].startswith("━━ demo  RUNNING  [live]  tick 1  t=0.02 s")
    assert lines[1:6] == [
        "● root (Sequence)  RUNNING",
        "├─ ● inner (Sequence)  RUNNING",
        "│  ├─ ✔ a (Success)  SUCCESS  — success",
        "│  └─ ● b (Running)  RUNNING  — running",
        "└─ ○ c (Success)  INVALID",
    ]
    assert '    /object = "red_cube"' in lines
    assert any(line.startswith("    /long = \"xxx") and line.endswith("...") and len(line) < 120 for line in lines)
    assert lines[-1] == "? human request q1: Uncork?"


def test_render_colours_and_silent_trees():
    text = render({"demo": snapshot()}, {"demo": 10.0}, [], color=True)
    assert "\x1b[32m✔ a\x1b[0m" in text and "\x1b[33m● b\x1b[0m" in text and "[silent]" in text


def test_watcher_follows_trees_and_requests_and_ignores_stale_snapshots():
    bus = LocalBus()
    changes: list[str] = []
    watcher = TreeWatcher(bus, on_change=lambda kind, msg: changes.append(kind))
    tree = py_trees.trees.BehaviourTree(py_trees.behaviours.Success("only"))
    tree.blackboard = Blackboard()
    publisher = StatusPublisher(bus, "one")
    publisher.start(tree)
    first = watcher.trees["one"]
    tree.tick()
    publisher.tick(tree, 1, 0.1)
    publisher.stop(tree, tree.root.status)
    assert watcher.trees["one"]["seq"] == 2 and all_done(watcher.trees)
    bus.put(bus.keys.bt_status("one"), messages.encode(first))  # a late, older snapshot of the same run
    assert watcher.trees["one"]["seq"] == 2
    bus.put(bus.keys.hri_request, messages.hri_request("q1", "Cap the glass?"))
    assert [r["id"] for r in watcher.view()[2]] == ["q1"]
    bus.put(bus.keys.hri_response, messages.hri_response("q1", "confirm"))
    assert watcher.view()[2] == []
    assert changes == ["status", "status", "status", "hri.request", "hri.response"]


def test_late_watcher_gets_the_latest_snapshot_by_query():
    bus = LocalBus()
    tree = py_trees.trees.BehaviourTree(py_trees.behaviours.Running("spin"))
    tree.blackboard = Blackboard()
    publisher = StatusPublisher(bus, "spinner")
    publisher.start(tree)
    tree.tick()
    publisher.tick(tree, 1, 0.1)
    watcher = TreeWatcher(bus)
    assert watcher.trees["spinner"]["root"] == "RUNNING" and watcher.trees["spinner"]["tick"] == 1


def test_run_monitor_until_done_fails_when_nothing_finished():
    out = io.StringIO()
    assert run_monitor(LocalBus(), out=out, duration=0.3, until_done=True) == 1
    assert out.getvalue() == "waiting for trees on the bus...\n"


def test_run_monitor_until_done_ends_on_a_drawn_final_frame(monkeypatch):
    """The tree finishing between a frame being drawn and the done check must still get its frame drawn
    (a CI run ended on a RUNNING frame although the monitor returned 0)."""
    bus = LocalBus()
    tree = py_trees.trees.BehaviourTree(py_trees.behaviours.Success("only"))
    tree.blackboard = Blackboard()
    publisher = StatusPublisher(bus, "one")
    publisher.start(tree)  # a first snapshot, not done
    real_view = TreeWatcher.view

    def view_then_finish(self):
        seen = real_view(self)
        if b'"done":true' not in publisher.latest:
            tree.tick()
            publisher.stop(tree, tree.root.status)  # arrives just after this view was taken
        return seen

    monkeypatch.setattr(TreeWatcher, "view", view_then_finish)
    out = io.StringIO()
    assert run_monitor(bus, out=out, plain=True, color=False, duration=5, until_done=True) == 0
    last = out.getvalue().split("━━ ")[-1]
    assert last.startswith("one  SUCCESS  [done]"), last
