"""The channel: request lifecycle, stale and duplicate answers, expiry on the runner clock, the bus side."""

import logging

import pytest

from bt_runtime.bus import messages
from bt_runtime.bus.session import BusTimeout, LocalBus
from bt_runtime.core.clock import SteppedClock
from bt_runtime.hri.channel import CONFIRMED, EXPIRED, REFUSED, WITHDRAWN, HriChannel, parse_action


@pytest.fixture
def clock():
    return SteppedClock()


@pytest.fixture
def channel(clock):
    return HriChannel(clock)


def test_request_is_pending_until_confirmed(channel):
    req = channel.request("Uncork bottle_a", 10.0, action="uncap:bottle_a")
    assert [r.id for r in channel.pending()] == [req.id]
    assert channel.get(req.id).pending and req.deadline == 10.0
    assert channel.answer(req.id, "confirm", by="tester")
    got = channel.get(req.id)
    assert (got.state, got.by) == (CONFIRMED, "tester")
    assert channel.pending() == []


def test_refusal_keeps_the_reason(channel):
    req = channel.request("Cap the glass", 10.0)
    assert channel.answer(req.id, "refuse", "no lid at hand")
    assert (channel.get(req.id).state, channel.get(req.id).reason) == (REFUSED, "no lid at hand")


def test_ids_are_unique_across_channels(clock):
    a, b = HriChannel(clock), HriChannel(clock)
    assert a.request("x", 1).id != b.request("x", 1).id


def test_duplicate_and_stale_answers_are_ignored_with_a_warning(channel, caplog):
    req = channel.request("Uncork bottle_a", 10.0)
    channel.answer(req.id, "confirm")
    with caplog.at_level(logging.WARNING, "bt_runtime.hri"):
        assert not channel.answer(req.id, "confirm")
        assert not channel.answer(req.id, "refuse")
        assert not channel.answer("nobody-1", "confirm")
    assert channel.get(req.id).state == CONFIRMED
    text = caplog.text
    assert f"duplicate answer (confirm) to request {req.id}" in text
    assert f"stale answer (refuse) to request {req.id}, already confirmed" in text
    assert "unknown request nobody-1" in text


def test_a_request_expires_on_the_runner_clock_and_late_answers_are_stale(channel, clock, caplog):
    req = channel.request("Take the glass", 1.0)
    clock.wait(0.99)
    assert channel.get(req.id).pending
    clock.wait(0.02)
    assert channel.get(req.id).state == EXPIRED
    with caplog.at_level(logging.WARNING, "bt_runtime.hri"):
        assert not channel.answer(req.id, "confirm")
    assert "already expired (no answer within 1 s)" in caplog.text


def test_withdrawn_request_takes_no_answer(channel, caplog):
    req = channel.request("Cap the glass", 10.0)
    assert channel.withdraw(req.id, "halted")
    assert not channel.withdraw(req.id)
    with caplog.at_level(logging.WARNING, "bt_runtime.hri"):
        assert not channel.answer(req.id, "confirm")
    assert channel.get(req.id).state == WITHDRAWN
    assert "already withdrawn (halted)" in caplog.text


def test_bad_answers_and_actions_are_errors(channel):
    req = channel.request("x", 1.0)
    with pytest.raises(ValueError, match="confirm' or 'refuse"):
        channel.answer(req.id, "maybe")
    with pytest.raises(ValueError, match="VERB:OBJECT"):
        channel.request("x", 1.0, action="uncork the bottle")
    assert parse_action("take:glass") == ("take", "glass")


def test_over_a_bus_requests_answers_and_closing_notices_flow(clock):
    bus = LocalBus()
    seen = {"request": [], "response": []}
    bus.subscribe(bus.keys.hri_request, seen["request"].append, kind="hri.request")
    bus.subscribe(bus.keys.hri_response, seen["response"].append, kind="hri.response")
    channel = HriChannel(clock, bus)
    req = channel.request("Uncork bottle_a", 5.0, action="uncap:bottle_a", node="uncork")
    published = seen["request"][0]
    assert (published["id"], published["action"], published["timeout"], published["node"]) == \
        (req.id, "uncap:bottle_a", 5.0, "uncork")
    assert published["deadline"] > 1e9  # wall time, for the views' countdown
    listed = bus.query(bus.keys.hri_request, kind="reply")[0]["result"]
    assert [r["id"] for r in listed] == [req.id]

    bus.put(bus.keys.hri_response, messages.hri_response(req.id, "confirm"))
    assert channel.get(req.id).state == CONFIRMED
    notice = seen["response"][-1]
    assert (notice["id"], notice["closed"]) == (req.id, "confirmed")
    assert bus.query(bus.keys.hri_request, kind="reply")[0]["result"] == []


def test_over_a_bus_other_runs_and_malformed_answers_are_dropped(clock, caplog):
    bus = LocalBus()
    channel = HriChannel(clock, bus)
    req = channel.request("Cap the glass", 5.0)
    with caplog.at_level(logging.WARNING):
        bus.put(bus.keys.hri_response, messages.hri_response("otherrun-1", "confirm"))
        bus.put(bus.keys.hri_response, b'{"v": 1, "kind": "hri.response", "id": "%s", "answer": "maybe"}'
                % req.id.encode())
        bus.put(bus.keys.hri_response, b"not json")
    assert channel.get(req.id).pending
    assert "otherrun-1" not in caplog.text  # not ours: another runner's business
    assert "malformed" in caplog.text


def test_expiry_is_published_so_views_drop_the_request(clock):
    bus = LocalBus()
    notices = []
    bus.subscribe(bus.keys.hri_response, notices.append, kind="hri.response")
    channel = HriChannel(clock, bus)
    req = channel.request("Take the glass", 0.5)
    clock.wait(0.6)
    assert channel.get(req.id).state == EXPIRED
    assert notices and notices[-1]["closed"] == "expired" and notices[-1]["answer"] == "refuse"


def test_closing_withdraws_pending_requests_and_leaves_the_bus(clock):
    bus = LocalBus()
    channel = HriChannel(clock, bus)
    req = channel.request("Cap the glass", 5.0)
    channel.close()
    assert channel.get(req.id).state == WITHDRAWN
    with pytest.raises(BusTimeout):
        bus.query(bus.keys.hri_request, kind="reply")
