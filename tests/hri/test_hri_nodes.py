"""AskHuman and HumanConfirmed in trees: confirm, refuse, timeout to a safe branch, halting withdraws."""

import logging

import pytest
from hri_helpers import build, node, tick
from py_trees.common import Status

from bt_runtime import Runner, TreeError
from bt_runtime.core.clock import SteppedClock
from bt_runtime.hri.channel import EXPIRED, WITHDRAWN, HriChannel


@pytest.fixture
def clock():
    return SteppedClock()


@pytest.fixture
def hri(clock):
    return HriChannel(clock)


ASK = """
root:
  Sequence:
    children:
      - AskHuman: {name: ask, prompt: Uncork bottle_a, action: "uncap:bottle_a", timeout: 5, out: "{req}"}
      - HumanConfirmed: {name: confirmed, request: "{req}"}
"""


def test_confirm_succeeds_and_the_confirmation_is_visible(tmp_path, clock, hri):
    tree = build(tmp_path, ASK, {"hri": hri}, clock)
    assert tick(tree, 3) == Status.RUNNING
    [req] = hri.pending()
    assert tree.blackboard.get("/req") == req.id and req.action == "uncap:bottle_a" and req.node == "ask"
    assert "waiting for a person (5 s left): Uncork bottle_a" in node(tree, "ask").feedback_message
    hri.answer(req.id, "confirm", by="Ana")
    assert tick(tree) == Status.SUCCESS
    assert node(tree, "ask").feedback_message == "confirmed by Ana"
    assert node(tree, "confirmed").status == Status.SUCCESS


def test_refusal_fails_with_the_reason(tmp_path, clock, hri):
    tree = build(tmp_path, ASK, {"hri": hri}, clock)
    tick(tree)
    hri.answer(hri.pending()[0].id, "refuse", "the cap is stuck", by="Ana")
    assert tick(tree) == Status.FAILURE
    assert node(tree, "ask").feedback_message == "refused by Ana: the cap is stuck"


def test_timeout_fails_the_node_and_the_fallback_takes_the_safe_branch(tmp_path, clock, hri):
    tree = build(tmp_path, """
        root:
          Fallback:
            memory: true  # the safe branch runs for a while: do not ask again meanwhile
            children:
              - AskHuman: {name: ask, prompt: Cap the glass, action: "cap:glass", timeout: 1.5, out: "{req}"}
              - Sequence:
                  children:
                    - Wait: {name: put the glass down, seconds: 1}
                    - SetBlackboard: {name: safe, key: put_back, value: true}
        """, {"hri": hri}, clock)
    result = Runner(tree, rate=50, time_limit=10).run()
    assert result.status == Status.SUCCESS and tree.blackboard.get("/put_back") is True
    assert 2.5 <= result.time <= 2.6
    assert len(hri.pending()) == 0 and hri.get(f"{hri.token}-2") is None  # asked once
    assert node(tree, "ask").feedback_message == "no answer within 1.5 s: Cap the glass"
    assert hri.get(tree.blackboard.get("/req")).state == EXPIRED


def test_halting_withdraws_the_request(tmp_path, clock, hri, caplog):
    tree = build(tmp_path, """
        root:
          Timeout:
            seconds: 0.5
            child: {AskHuman: {name: ask, prompt: Take the glass, action: "take:glass", out: "{req}"}}
        """, {"hri": hri}, clock)
    assert Runner(tree, rate=50, time_limit=5).run().status == Status.FAILURE
    req = hri.get(tree.blackboard.get("/req"))
    assert req.state == WITHDRAWN and req.reason == "ask was halted"
    assert hri.pending() == []
    with caplog.at_level(logging.WARNING, "bt_runtime.hri"):
        assert not hri.answer(req.id, "confirm")
    assert "stale answer" in caplog.text


def test_human_confirmed_fails_until_confirmed(tmp_path, clock, hri):
    req = hri.request("Is the area clear?", 10)
    tree = build(tmp_path, 'root: {HumanConfirmed: {request: "{req}"}}\n', {"hri": hri}, clock)
    tree.blackboard.set("/req", req.id)
    assert tick(tree) == Status.FAILURE
    hri.answer(req.id, "confirm")
    assert tick(tree) == Status.SUCCESS
    tree.blackboard.set("/req", "nobody-1")
    assert tick(tree) == Status.FAILURE and tree.root.feedback_message == "no request 'nobody-1'"


def test_a_malformed_action_is_a_file_error_with_its_location(tmp_path, clock, hri):
    with pytest.raises(TreeError, match=r"tree.yaml:3:3: AskHuman: action must look like VERB:OBJECT"):
        build(tmp_path, 'root:\n  AskHuman: {prompt: x, action: "uncork bottle"}\n', {"hri": hri}, clock)


def test_a_malformed_action_from_the_blackboard_fails_the_node(tmp_path, clock, hri):
    tree = build(tmp_path, 'root: {AskHuman: {prompt: x, action: "{what}"}}\n', {"hri": hri}, clock)
    tree.blackboard.set("/what", "uncork")
    assert tick(tree) == Status.FAILURE and "VERB:OBJECT" in tree.root.feedback_message
    assert hri.pending() == []


def test_without_the_hri_service_the_node_fails_naming_it(tmp_path, clock):
    tree = build(tmp_path, "root: {AskHuman: {prompt: x}}\n", {}, clock)
    assert tick(tree) == Status.FAILURE and "service 'hri' is not available" in tree.root.feedback_message
