"""The zenoh wrapper on loopback: keys, put/subscribe, queries, malformed messages, config passthrough."""

from __future__ import annotations

import logging

import pytest
from bus_fakes import free_port, loopback, put_until_heard, query_until_answered, wait_until

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig, BusTimeout, Keys, LocalBus
from bt_runtime.util.errors import UserError


@pytest.fixture
def pair():
    port = free_port()
    a = Bus(loopback(listen=[port], prefix="test/zenoh"))
    b = Bus(loopback(connect=[port], prefix="test/zenoh"))
    yield a, b
    b.close()
    a.close()


def test_keys_under_the_prefix():
    keys = BusConfig(robot="xarm6").keys
    assert (keys.state, keys.vision_objects, keys.hri_request, keys.hri_response, keys.command) == (
        "cobot/xarm6/state", "cobot/xarm6/vision/objects", "cobot/xarm6/hri/request", "cobot/xarm6/hri/response",
        "cobot/xarm6/driver/command")
    assert keys.bt_status("pour drink/2") == "cobot/xarm6/bt/pour_drink_2/status"
    assert keys.all_status == "cobot/xarm6/bt/*/status"
    assert BusConfig(robot="lab arm").keys.prefix == "cobot/lab_arm"
    assert Keys("/site/cell1/").state == "site/cell1/state"


def test_put_and_subscribe_drop_malformed_messages_with_a_warning(pair, caplog):
    a, b = pair
    got: list[dict] = []
    b.subscribe(b.keys.hri_response, got.append, kind="hri.response")
    assert put_until_heard(a, a.keys.hri_response, messages.hri_response("probe", "confirm"), lambda: got)
    with caplog.at_level(logging.WARNING, logger="bt_runtime.bus"):
        a.put(a.keys.hri_response, b"\xff\xfe not json")
        a.put(a.keys.hri_response, messages.encode(messages.hri_request("q0", "wrong kind")))
        a.put(a.keys.hri_response, messages.hri_response("q1", "confirm"))
        assert wait_until(lambda: got[-1]["id"] != "probe")
    assert [m for m in got if m["id"] != "probe"] == [messages.hri_response("q1", "confirm")]
    assert "ignored a malformed message on test/zenoh/hri/response: not JSON" in caplog.text


def test_a_failing_callback_is_logged_and_the_subscription_lives_on(pair, caplog):
    a, b = pair
    got: list[dict] = []

    def fragile(msg):
        got.append(msg)
        if len(got) == 1:
            raise RuntimeError("boom")
    b.subscribe(b.keys.heartbeat, fragile, kind="heartbeat")
    with caplog.at_level(logging.ERROR, logger="bt_runtime.bus"):
        assert put_until_heard(a, a.keys.heartbeat, messages.message("heartbeat", client="c", time=0.0),
                               lambda: len(got) >= 2)   # the first one raised
    assert "handler for test/zenoh/driver/heartbeat failed" in caplog.text


def test_query_and_queryable(pair):
    a, b = pair
    a.queryable(a.keys.command, lambda msg: messages.message("reply", ok=True, result=msg["op"]), kind="command")
    reply = query_until_answered(b, b.keys.command, messages.message("command", client="c", op="ping", args={}),
                                 kind="reply")
    assert reply == [{"v": 1, "kind": "reply", "ok": True, "result": "ping"}]
    bad = b.query(b.keys.command, {"v": 1, "kind": "command", "op": "ping"}, kind="reply")
    assert bad[0]["ok"] is False and "malformed command" in bad[0]["error"]
    with pytest.raises(BusTimeout, match="no reply on test/zenoh/nothing/here"):
        b.query("test/zenoh/nothing/here", timeout=0.3)


def test_zenoh_config_file_is_passed_through_and_options_apply_on_top(tmp_path):
    port = free_port()
    conf = tmp_path / "zenoh.json5"
    conf.write_text(f'{{ mode: "peer", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }}, '
                    'scouting: { multicast: { enabled: false } } }')
    with Bus(BusConfig(config_file=str(conf), prefix="test/conf")) as a, \
            Bus(loopback(connect=[port], prefix="test/conf")) as b:
        got: list[dict] = []
        b.subscribe(b.keys.heartbeat, got.append)
        assert put_until_heard(a, a.keys.heartbeat, messages.message("heartbeat", client="x", time=1.0), lambda: got)


def test_bad_bus_settings_are_user_errors(tmp_path):
    with pytest.raises(UserError, match="zenoh config file '.*missing.json5' does not exist"):
        Bus(BusConfig(config_file=str(tmp_path / "missing.json5")))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(UserError, match="zenoh config file"):
        Bus(BusConfig(config_file=str(bad)))
    with pytest.raises(UserError, match="cannot join the zenoh bus|bad bus setting"):
        Bus(BusConfig(listen=["nonsense://here"], multicast=False))


def test_local_bus_has_the_same_behaviour():
    bus = LocalBus(BusConfig(prefix="test/local"))
    got: list[dict] = []
    sub = bus.subscribe("test/local/**", got.append)
    bus.put(bus.keys.hri_response, b"garbage")
    bus.put(bus.keys.hri_response, messages.hri_response("q", "refuse"))
    assert got == [messages.hri_response("q", "refuse")]
    sub.undeclare()
    bus.put(bus.keys.hri_response, messages.hri_response("q", "refuse"))
    assert len(got) == 1
    bus.queryable(bus.keys.command, lambda msg: messages.message("reply", ok=True), kind="command")
    assert bus.query(bus.keys.command, messages.message("command", client="c", op="x", args={}))[0]["ok"]
    with pytest.raises(BusTimeout):
        bus.query(bus.keys.state)
