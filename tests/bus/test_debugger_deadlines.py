"""A pause ends as a tick does when a deadline passes: a Timeout above the paused node fails it, the time
limit ends the run, each when its deadline comes (the paused time counts); the paused node never starts.
The debugger sits on a LocalBus, and nobody resumes."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from bt_runtime import load_tree
from bt_runtime.bus.session import LocalBus
from bt_runtime.run.debugger import Debugger
from bt_runtime.run.runner import Runner

TREE = """version: 1
name: guarded
root:
  Timeout:
    seconds: {limit}
    child:
      Sequence:
        name: job
        children:
          - Wait: {{name: a, seconds: 0.1}}
          - Wait: {{name: b, seconds: 0.1}}
"""


def paused_run(tmp_path, limit: float, time_limit: float | None):
    path = tmp_path / "guarded.yaml"
    path.write_text(TREE.format(limit=limit))
    tree = load_tree(path)
    debugger = Debugger(tree, LocalBus(), lambda: None, breakpoints=["b"])
    result = Runner(tree, rate=50, time_limit=time_limit, debugger=debugger).run()
    b = next(node for node in tree.root.iterate() if node.name == "b")
    return result, b, debugger


@pytest.mark.parametrize(("limit", "time_limit", "reason", "feedback", "ended"), [
    (0.5, None, "finished", "timed out after 0.5 s", 0.5),  # the Timeout fails at the tick after its deadline
    (100, 0.4, "time limit", "", 0.4),
])
def test_a_deadline_ends_the_pause_and_the_paused_node_never_starts(tmp_path, limit, time_limit, reason, feedback,
                                                                   ended):
    result, b, debugger = paused_run(tmp_path, limit, time_limit)
    assert (result.status, result.reason) == (Status.FAILURE, reason)
    assert ended <= result.time < ended + 0.1  # the paused time counted, up to the deadline
    assert b.status == Status.INVALID and b.feedback_message == ""  # never initialised, never halted
    root = b
    while root.parent is not None:
        root = root.parent
    assert root.feedback_message.startswith(feedback) and bool(root.feedback_message) == bool(feedback)
    assert debugger.paused is None and debugger.state()["running"] is False
