"""Recordings carry the planned and executed trajectories and the objects of a vision process on the bus;
`serve driver --record` writes the robot side of a run on the arm's machine."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from py_trees.common import Status

from bt_runtime import load_tree
from bt_runtime.bus.session import LocalBus
from bt_runtime.cli.main import main
from bt_runtime.core.context import Context
from bt_runtime.observe.mcap_recorder import McapRecorder
from drivers.robot import Motion, Robot
from perception.remote import RemoteVision
from tests.bus.bus_fakes import free_port

ROOT = Path(__file__).resolve().parents[2]
TARGETS = ([0.35, 0.10, 0.25], [0.40, -0.05, 0.30])
MOVES = ("version: 1\nname: moves\nroot:\n  Sequence:\n    children:\n"
         + "".join(f"      - MoveTo: {{pose: {{position: {p}}}}}\n" for p in TARGETS))


def read(path: Path) -> tuple[object, dict[str, list[dict]]]:
    """The file's summary and its messages by topic, each validated against its channel's JSON Schema."""
    by_topic: dict[str, list[dict]] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            msg = json.loads(message.data)
            jsonschema.validate(msg, json.loads(schema.data))
            by_topic.setdefault(channel.topic, []).append(dict(msg, log_time=message.log_time))
    return summary, by_topic


def ends(msg: dict) -> tuple[np.ndarray, np.ndarray]:
    """First and last position of a foxglove.PosesInFrame."""
    return tuple(np.array([msg["poses"][k]["position"][a] for a in "xyz"]) for k in (0, -1))


def test_a_simulated_run_records_each_planned_path_and_the_path_the_tcp_took(tmp_path):
    tree, out = tmp_path / "moves.yaml", tmp_path / "moves.mcap"
    tree.write_text(MOVES)
    assert main(["run", str(tree), "--seed", "0", "--record", str(out)]) == 0
    _, topics = read(out)
    planned, executed = topics["/trajectory/planned"], topics["/trajectory/executed"]
    assert len(planned) == len(executed) == len(TARGETS)
    for plan, went, target in zip(planned, executed, TARGETS, strict=True):
        assert plan["frame_id"] == "base" and len(plan["poses"]) > 10   # MoveTo's jerk-limited samples
        start, end = ends(plan)
        assert end == pytest.approx(target, abs=1e-6)                   # the commanded target (to 1 um)
        went_start, went_end = ends(went)
        assert went_start == pytest.approx(start, abs=0.01)           # the TCP was where the plan began
        assert went_end == pytest.approx(target, abs=0.002)           # and ended on the target
        assert went["log_time"] > plan["log_time"]                     # published when the motion ended
    assert ends(planned[1])[0] == pytest.approx(TARGETS[0], abs=0.002)  # the second starts where the first ended


class Driver(Robot):
    """A driver stand-in: `move_to` planned inside like the xArm's (`plans_itself`), or through its own
    `execute` like SimRobot's. A motion is done, at its target, at the third `advance()` after it started."""

    def __init__(self, plans_itself: bool):
        self.plans_itself, self.position, self.motions, self.target = plans_itself, np.array([0.3, 0.0, 0.3]), [], None

    def advance(self):
        for motion in self.motions:
            motion.progress += 0.4
            if motion.progress >= 1.0 and motion.running:
                motion.status, self.position = "done", self.target

    def state(self):
        return SimpleNamespace(time=0.0, joints=np.zeros(6), gripper=850.0, position=self.position.copy(),
                               orientation=np.array([1.0, 0.0, 0.0, 0.0]))

    def execute(self, trajectory):
        self.motions.append(Motion())
        self.target = np.asarray(trajectory.position[-1], float)
        return self._tell(self.motions[-1], trajectory.position, trajectory.orientation, trajectory.t)

    def move_to(self, position, orientation, speed=None, acc=None):
        if not self.plans_itself:
            line = np.linspace(self.position, position, 5)
            return self.execute(SimpleNamespace(t=np.linspace(0, 1, 5), position=line, orientation=[orientation] * 5))
        self.motions.append(Motion())
        self.target = np.asarray(position, float)
        return self._tell(self.motions[-1], position, orientation)

    def stop(self):
        pass

    def gripper(self, position):
        return Motion(status="done")


@pytest.mark.parametrize("plans_itself, poses", [(False, 5), (True, 2)])
def test_a_move_to_is_one_planned_path_whether_the_driver_plans_it_or_executes_it(tmp_path, plans_itself, poses):
    driver, out = Driver(plans_itself), tmp_path / "driver.mcap"
    recorder = McapRecorder(out)
    recorder.watch_robot(driver)
    driver.move_to([0.4, 0.1, 0.2], [1.0, 0.0, 0.0, 0.0])
    for _ in range(3):
        driver.advance()
        recorder.record_robot()
    recorder.close()
    driver.move_to([0.3, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0])   # after close: not the recorder's
    _, topics = read(out)
    (plan,), (went,) = topics["/trajectory/planned"], topics["/trajectory/executed"]
    assert len(plan["poses"]) == poses
    assert ends(plan)[0] == pytest.approx([0.3, 0.0, 0.3]) and ends(plan)[1] == pytest.approx([0.4, 0.1, 0.2])
    assert len(went["poses"]) == 4    # at the hand-over, then the three samples until it was done


def test_a_planned_trajectory_is_recorded_at_50_hz_of_its_time_with_its_last_pose(tmp_path):
    """A 1.01 s trajectory at the controller's 2 ms: a pose every 20 ms (51) and the last, not 506."""
    driver, out = Driver(plans_itself=False), tmp_path / "dense.mcap"
    t = np.arange(506) * 0.002
    line = np.linspace([0.3, 0.0, 0.3], [0.5, 0.0, 0.3], len(t))
    recorder = McapRecorder(out)
    recorder.watch_robot(driver)
    driver.execute(SimpleNamespace(t=t, position=line, orientation=np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))))
    recorder.close()
    _, topics = read(out)
    (plan,) = topics["/trajectory/planned"]
    xs = [pose["position"]["x"] for pose in plan["poses"]]
    assert len(xs) == 52 and xs[0] == 0.3 and xs[-1] == 0.5
    assert np.diff(xs[:-1]) == pytest.approx(0.2 / 505 * 10, abs=2e-6)   # every 10th sample (to 1 um)


def test_objects_from_a_vision_process_on_the_bus_are_recorded_with_their_transforms(tmp_path):
    bus, out = LocalBus(), tmp_path / "remote.mcap"
    tree = load_tree_text(tmp_path, "version: 1\nroot: Success\n")
    context = Context(services={"bus": bus, "vision": RemoteVision(bus)})
    recorder = McapRecorder(out)
    recorder.start(tree, context)
    cube = {"name": "red_cube", "tag_id": 1, "position": [0.5, 0.02, 0.02], "quaternion": [0, 0, 0.6, 0.8],
            "yaw": 1.287, "grasp_position": [0.5, 0.02, 0.02], "timestamp": 9.9, "confidence": 1.0,
            "observations": 10, "ambiguous": False, "candidates": [], "camera": "wrist_cam"}
    bus.put(bus.keys.vision_objects, {"v": 1, "kind": "objects", "time": 10.0, "frame": "base", "objects": [cube]})
    assert context.services["vision"].locate("red_cube", max_age=10).position.tolist() == cube["position"]
    recorder.stop(tree, Status.SUCCESS)
    bus.put(bus.keys.vision_objects, {"v": 1, "kind": "objects", "time": 11.0, "frame": "base", "objects": []})
    _, topics = read(out)
    (snapshot,) = topics["/vision/objects"]    # the one sent while recording
    assert snapshot["time"] == 10.0 and snapshot["objects"][0]["name"] == "red_cube"
    (tf,) = topics["/tf"]
    assert tf["child_frame_id"] == "red_cube" and tf["rotation"] == {"x": 0, "y": 0, "z": 0.6, "w": 0.8}


def load_tree_text(tmp_path: Path, text: str):
    path = tmp_path / "tree.yaml"
    path.write_text(text)
    return load_tree(path)


@pytest.mark.slow
def test_serve_driver_records_the_robot_state_and_what_it_executed_until_sigterm(tmp_path):
    """A simulated driver (with its wrist camera's objects) records; a remote run records the objects it
    got over the bus; the driver's file is complete after SIGTERM."""
    tree, driver_file, run_file = tmp_path / "moves.yaml", tmp_path / "driver.mcap", tmp_path / "run.mcap"
    tree.write_text(MOVES)
    port = free_port()
    driver = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "driver", "--robot", "sim", "--vision",
                               "--vision-rate", "5", "--record", str(driver_file), "--no-multicast",
                               "--listen", f"tcp/127.0.0.1:{port}"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert f"recording to {driver_file}" in driver.stdout.readline(), driver.stderr.read()
        assert main(["run", str(tree), "--robot", "remote", "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}",
                     "--record", str(run_file)]) == 0
        driver.send_signal(signal.SIGTERM)
        out, err = driver.communicate(timeout=20)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.communicate()
    assert driver.returncode == 0, err
    assert f"recording: {driver_file}" in out
    summary, topics = read(driver_file)
    assert summary is not None and summary.statistics.message_count > 0   # finished: summary and index written
    joints, tcp = topics["/robot/joints"], [m for m in topics["/tf"] if m["child_frame_id"] == "tcp"]
    span = (joints[-1]["log_time"] - joints[0]["log_time"]) / 1e9
    assert len(joints) == len(topics["/robot/gripper"]) == len(tcp) > 50 * span   # the state at ~100 Hz
    assert np.array([ends(p)[1] for p in topics["/trajectory/planned"]]) == pytest.approx(np.array(TARGETS), abs=1e-6)
    assert ends(topics["/trajectory/executed"][-1])[1] == pytest.approx(TARGETS[-1], abs=0.002)
    assert any(o["name"] == "red_cube" for m in topics["/vision/objects"] for o in m["objects"])
    _, run_topics = read(run_file)     # the runner's side: objects from the bus, the same plans
    assert run_topics["/vision/objects"] and {"tcp", "red_cube"} <= {m["child_frame_id"] for m in run_topics["/tf"]}
    run_plans = np.array([ends(p)[1] for p in run_topics["/trajectory/planned"]])
    assert run_plans == pytest.approx(np.array(TARGETS), abs=1e-6)


def test_serve_driver_refuses_a_recording_path_before_starting(tmp_path, capsys):
    assert main(["serve", "driver", "--robot", "sim", "--no-multicast", "--record", str(tmp_path / "arm.json")]) == 2
    assert "--record" in (err := capsys.readouterr().err) and "name it *.mcap" in err and "Traceback" not in err
    assert main(["serve", "driver", "--robot", "sim", "--no-multicast", "--record", str(tmp_path / "no" / "arm.mcap")]) == 2
    assert "no such folder" in capsys.readouterr().err
