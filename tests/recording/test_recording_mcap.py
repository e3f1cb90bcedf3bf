"""`run --record run.mcap`: an MCAP file with the tree's events and the robot state as Foxglove schemas,
that `replay` reads as it reads the JSONL flight log; bad paths and files get one clear message."""

from __future__ import annotations

import base64
import json
from types import SimpleNamespace

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from bt_runtime import load_tree
from bt_runtime.cli.main import main
from bt_runtime.core.context import Context
from bt_runtime.observe.mcap_recorder import STATE_PERIOD, TOPICS, McapRecorder
from bt_runtime.observe.recorder import FlightRecorder
from bt_runtime.observe.replay import read_log, timeline
from bt_runtime.run.runner import Runner

TREE = ("version: 1\nname: rec\nblackboard: {n: 1}\nroot:\n  Sequence:\n    children:\n"
        "      - Fallback: {children: [Failure, {SetBlackboard: {key: n, value: 2}}]}\n"
        "      - Wait: {seconds: 0.2}\n")


class Arm:
    """A robot stand-in: `state()` as drivers' RobotState has it (the TCP rises 1 mm per call)."""

    def __init__(self):
        self.calls = 0

    def state(self):
        self.calls += 1
        return SimpleNamespace(time=0.02 * self.calls, joints=np.full(6, 0.1), gripper=850.0,
                               position=np.array([0.3, 0.0, 0.2 + 0.001 * self.calls]),
                               orientation=np.array([1.0, 0.0, 0.0, 0.0]))


def record(tmp_path):
    tree_path = tmp_path / "rec.yaml"
    tree_path.write_text(TREE)
    arm = Arm()
    tree = load_tree(tree_path, context=Context(services={"robot": arm}))
    mcap_path, log_path = tmp_path / "run.mcap", tmp_path / "run.jsonl"
    result = Runner(tree, rate=50.0, observers=[McapRecorder(mcap_path), FlightRecorder(log_path)]).run()
    return result, mcap_path, log_path, arm


def test_recording_replays_as_the_flight_log_does_and_carries_the_robot_as_foxglove_transforms(tmp_path):
    result, mcap_path, log_path, arm = record(tmp_path)
    assert result.status.name == "SUCCESS"
    from_mcap, from_jsonl = read_log(mcap_path), read_log(log_path)
    assert timeline(from_mcap) == timeline(from_jsonl)
    assert from_mcap.end["status"] == "SUCCESS" and from_mcap.nodes == from_jsonl.nodes
    assert any(ev["ev"] == "bb" and ev["key"] == "/n" and ev["value"] == 2 for ev in from_mcap.events)
    with open(mcap_path, "rb") as stream:
        reader = make_reader(stream)
        by_topic: dict[str, list] = {}
        for schema, channel, message in reader.iter_messages():
            assert schema.name == TOPICS[channel.topic][0] and channel.message_encoding == "json"
            by_topic.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data),
                                                            json.loads(schema.data)))
    # no vision, no person, and a robot that is never commanded
    assert set(by_topic) == set(TOPICS) - {"/camera/wrist", "/vision/objects", "/hri", "/trajectory/planned",
                                           "/trajectory/executed"}
    tf = by_topic["/tf"]
    # at start, after every other tick (STATE_PERIOD 40 ms at 50 Hz), and at the end
    assert STATE_PERIOD == pytest.approx(0.04) and len(tf) == arm.calls == 2 + result.ticks // 2
    for _, msg, schema in tf:
        jsonschema.validate(msg, schema)
        assert msg["parent_frame_id"] == "base" and msg["child_frame_id"] == "tcp"
    assert tf[-1][1]["translation"]["z"] == pytest.approx(0.2 + 0.001 * arm.calls)
    stamps = [sec * 10**9 + nsec for sec, nsec in ((m["timestamp"]["sec"], m["timestamp"]["nsec"]) for _, m, _ in tf)]
    assert stamps == [t for t, _, _ in tf] and stamps == sorted(stamps)
    assert np.diff(stamps[:-1]) / 1e9 == pytest.approx(np.full(len(stamps) - 2, 0.04), abs=1e-6)
    assert (stamps[-1] - stamps[0]) / 1e9 == pytest.approx(result.time, abs=0.03)  # the run clock's span
    assert by_topic["/robot/joints"][0][1]["position"] == [0.1] * 6


def test_record_and_replay_refuse_bad_paths_and_files_with_one_message(tmp_path, capsys):
    tree_path = tmp_path / "ok.yaml"
    tree_path.write_text("version: 1\nroot: Success\n")
    assert main(["run", str(tree_path), "--robot", "none", "--record", str(tmp_path / "run.json")]) == 2
    assert "name it *.mcap" in capsys.readouterr().err
    assert main(["run", str(tree_path), "--robot", "none", "--record", str(tmp_path / "no" / "run.mcap")]) == 2
    assert "no such folder" in capsys.readouterr().err
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not an mcap file at all")
    assert main(["replay", str(broken)]) == 2
    err = capsys.readouterr().err
    assert f"{broken}: not a readable MCAP recording" in err and "Traceback" not in err
    assert main(["run", str(tree_path), "--robot", "none", "--record", str(tmp_path / "ok.mcap")]) == 0
    assert main(["replay", str(tmp_path / "ok.mcap")]) == 0
    assert "end: SUCCESS" in capsys.readouterr().out


@pytest.mark.slow
def test_a_simulated_run_records_the_wrist_camera_and_what_it_saw(tmp_path):
    """pick_and_place in MuJoCo: JPEG frames with the markers drawn, the objects, and their transforms."""
    import cv2

    out = tmp_path / "pick.mcap"
    assert main(["run", "trees/pick_and_place.yaml", "--seed", "0", "--record", str(out)]) == 0
    frames, objects, children = [], [], set()
    with open(out, "rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages(
                topics=["/camera/wrist", "/vision/objects", "/tf"]):
            msg = json.loads(message.data)
            if channel.topic == "/camera/wrist":
                jsonschema.validate(msg, json.loads(schema.data))
                frames.append(msg)
            elif channel.topic == "/vision/objects":
                objects.append(msg)
            else:
                children.add(msg["child_frame_id"])
    # in the simulation the camera renders only when a node looks (the cube survey, the tray): each such
    # frame is recorded with its objects
    assert len(frames) >= 2 and len(frames) == len(objects) and frames[0]["format"] == "jpeg"
    image = cv2.imdecode(np.frombuffer(base64.b64decode(frames[-1]["data"]), np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (480, 640, 3)
    assert any(o["name"] == "red_cube" for snapshot in objects for o in snapshot["objects"])
    assert {"tcp", "red_cube", "tray"} <= children


@pytest.mark.slow
def test_a_run_with_the_person_records_the_requests_and_how_they_closed(tmp_path):
    out = tmp_path / "hrc.mcap"
    assert main(["run", "trees/pour_drink_hrc.yaml", "--seed", "0", "--human-delay", "0.5", "--record", str(out)]) == 0
    with open(out, "rb") as stream:
        events = [json.loads(m.data) for _, _, m in make_reader(stream).iter_messages(topics=["/hri"])]
    opened = [e for e in events if e["state"] == "pending"]
    closed = {e["id"]: e["state"] for e in events if e["state"] != "pending"}
    assert opened and all(closed.get(e["id"]) == "confirmed" for e in opened)
