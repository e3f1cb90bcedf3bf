"""A value that a node writes, read by another node's parameter through a `{key}`, is checked when it is
read, as the file's literals are: a bad one fails the reading node (the tree's own failure path) with a
message naming the parameter, the reference and the writer, never a traceback (red-team C3)."""

from __future__ import annotations

import math

import pytest
from helpers import build, run, tick
from py_trees.common import Status

LATER = """
    blackboard: {s: 1.0}
    root:
      Sequence:
        children:
          - StorePose: {name: store, pose: {position: [0.3, 0, 0.2]}, out: "{pose}"}
          - SetBlackboard: {name: choose, key: s, value: VALUE}
          - Wait: {name: wait, seconds: "{s}"}
"""


@pytest.mark.parametrize("value, problem", [
    ("abc", "must be a number, not a string ('abc')"), ("-2", "must be at least 0, got -2"),
    ("100000", "must be at most 86400, got 100000"), ('"{pose}"', "must be a number, not a mapping")])
def test_a_value_written_at_run_time_fails_the_node_that_reads_it_naming_the_writer(tmp_path, value, problem):
    tree = build(tmp_path, LATER.replace("VALUE", value))  # `s` is written before it is read: not checked before
    result = run(tree)
    assert result.status == Status.FAILURE and result.ticks == 1
    assert tree.root.children[2].feedback_message == (
        f"'seconds' {problem}, read from {{s}} (written by SetBlackboard 'choose' at {tmp_path / 'tree.yaml'}:9:9)")


def test_an_output_names_its_writer(tmp_path):
    tree = build(tmp_path, LATER.replace("VALUE", "1").replace('seconds: "{s}"', 'seconds: "{pose}"'))
    assert run(tree).status == Status.FAILURE
    assert tree.root.children[2].feedback_message == (
        "'seconds' must be a number, not a mapping, read from {pose} (written by StorePose 'store' at "
        f"{tmp_path / 'tree.yaml'}:8:9)")


def test_a_condition_rechecks_what_it_reads_on_every_tick(tmp_path):
    tree = build(tmp_path, 'blackboard: {v: 1}\nroot: {CheckBlackboard: {key: v, equals: "{v}"}}\n')
    assert tick(tree) == Status.SUCCESS
    tree.blackboard.set("/v", [1.0, math.nan], "set by the test")
    assert tick(tree) == Status.FAILURE
    assert tree.root.feedback_message == "'equals' must hold finite numbers only, got nan at [1], read from {v} (set by the test)"
