"""The message schema: valid messages pass, malformed ones are named precisely and dropped with a warning."""

from __future__ import annotations

import json
import logging
from types import SimpleNamespace

import numpy as np
import pytest

from bt_runtime.bus import messages
from bt_runtime.bus.messages import MessageError


def state(**over):
    base = SimpleNamespace(time=1.5, joints=np.zeros(6), position=np.array([0.3, 0, 0.2]),
                           orientation=np.array([0, 0, 0, 1.0]), gripper=850, moving=False, error=None, error_code=0)
    return messages.state_message(SimpleNamespace(**{**vars(base), **over}))


def test_state_message_round_trips():
    msg = messages.decode(messages.encode(state(joints=np.arange(6.0))), "state")
    assert msg["v"] == messages.VERSION and msg["joints"] == [0, 1, 2, 3, 4, 5] and msg["moving"] is False


@pytest.mark.parametrize("payload, error", [
    (b"{not json", "not JSON"),
    (b"[1, 2]", "expected a JSON object, got list"),
    (b'{"kind": "state"}', "unsupported schema version None"),
    (b'{"v": 99, "kind": "state"}', "unsupported schema version 99"),
    (b'{"v": 1, "kind": "teleport"}', "unknown message kind 'teleport'"),
    (b'{"v": 1, "kind": "hri.response", "id": "q1"}', "hri.response message: missing field 'answer'"),
    (b'{"v": 1, "kind": "hri.response", "id": "q1", "answer": "maybe"}', "'answer' must be one of confirm, refuse"),
    (b'{"v": 1, "kind": "heartbeat", "client": "c", "time": true}', "'time' must be int or float"),
    # red-team D3, D5, D6: non-finite numbers (JSON has none; Python's parser takes NaN, Infinity, 1e999)
    (b'{"v": 1, "kind": "heartbeat", "client": "c", "time": NaN}', "NaN is not a JSON number"),
    (b'{"v": 1, "kind": "command", "client": "c", "op": "move_to", "args": {"speed": Infinity}}',
     "Infinity is not a JSON number"),
    (b'{"v": 1, "kind": "heartbeat", "client": "c", "time": 1e999}', "1e999 is out of range"),
    (b"[" * 100_000 + b"]" * 100_000, "nested too deep"),
])
def test_malformed_payloads_are_named(payload, error):
    with pytest.raises(MessageError, match=error.replace("(", r"\(").replace(")", r"\)")):
        messages.decode(payload)


def test_an_oversized_payload_is_refused_before_parsing():
    """D11: a 200 MB query was parsed whole (a 909 ms gap in the driver's state)."""
    big = b'{"v": 1, "kind": "heartbeat", "client": "' + b"a" * (32 * 2**20) + b'", "time": 1}'
    with pytest.raises(MessageError, match="more than the 32 MB a message may have"):
        messages.decode(big)


def test_state_vectors_are_checked():
    msg = json.loads(messages.encode(state()))
    msg["joints"] = [0.0] * 5
    with pytest.raises(MessageError, match="'joints' must be a list of 6 finite numbers"):
        messages.validate(msg)
    msg["joints"] = [0.0] * 5 + ["x"]
    with pytest.raises(MessageError, match="joints"):
        messages.validate(msg)


def test_unknown_fields_are_ignored_so_newer_senders_can_add_some():
    msg = json.loads(messages.encode(messages.hri_response("q1", "refuse")))
    msg["extra"] = {"added": "later"}
    assert messages.validate(msg)["answer"] == "refuse"


def test_wrong_kind_is_refused():
    with pytest.raises(MessageError, match="expected a state message, got hri.request"):
        messages.decode(messages.encode(messages.hri_request("q", "ok?", None)), "state")


def test_read_drops_malformed_messages_with_one_warning_per_interval(caplog):
    with caplog.at_level(logging.WARNING, logger="bt_runtime.bus"):
        assert messages.read(b"garbage", "test/read/key") is None
        assert messages.read(b"garbage", "test/read/key") is None  # within the interval: counted, not logged
        assert messages.read(messages.encode(state()), "test/read/key", "state") is not None
    warnings = [r.getMessage() for r in caplog.records]
    assert warnings == ["ignored a malformed message on test/read/key: not JSON: Expecting value: line 1 column 1 "
                        "(char 0)"]


def test_dumps_converts_numpy_dataclasses_and_non_finite_numbers():
    from drivers.robot import Limits
    text = messages.dumps({"a": np.float32(0.5), "b": np.arange(3), "limits": Limits(), "nan": float("nan"),
                           "obj": object})
    value = json.loads(text)
    assert value["a"] == 0.5 and value["b"] == [0, 1, 2] and value["nan"] is None
    assert value["limits"]["max_tcp_speed"] == Limits().max_tcp_speed and value["obj"] == "<class 'object'>"


def test_hri_messages():
    assert messages.hri_request("q1", "Uncork?", 12.5) == {"v": 1, "kind": "hri.request", "id": "q1",
                                                           "prompt": "Uncork?", "deadline": 12.5}
    with pytest.raises(MessageError, match="answer"):
        messages.hri_response("q1", "yes")


def test_objects_message_takes_the_vision_snapshot():
    snapshot = {"time": 2.0, "unknown_ids": [7], "objects": [
        {"name": "red_cube", "tag_id": 1, "position": [0.4, 0.1, 0.02], "quaternion": [0, 0, 0, 1], "yaw": 0.0}]}
    msg = messages.decode(messages.encode(messages.message("objects", **snapshot)), "objects")
    assert msg["objects"][0]["name"] == "red_cube"
    snapshot["objects"][0]["position"] = [0.4, 0.1]
    with pytest.raises(MessageError, match="'objects' must be a list of objects, each with a name"):
        messages.message("objects", **snapshot)
