"""The recorder hears the robot, the person and the camera through listeners, and takes every one of them
back when it closes: services that outlive a recording (a second run in the same process) neither keep
the old recorder alive nor feed it."""

from __future__ import annotations

import gc
import logging
import weakref
from types import SimpleNamespace

import numpy as np
from mcap.reader import make_reader

from bt_runtime import load_tree
from bt_runtime.core.clock import SteppedClock
from bt_runtime.core.context import Context
from bt_runtime.hri.channel import HriChannel
from bt_runtime.observe.mcap_recorder import McapRecorder
from drivers.robot import RobotError
from perception.camera import Frame
from perception.service import VisionService
from tests.recording.test_recording_paths import Driver

DOWN = [1.0, 0.0, 0.0, 0.0]


class StillCamera:
    """A camera that never moves and sees an empty grey table."""

    def now(self) -> float:
        return 0.0

    def read(self) -> Frame:
        return Frame(rgb=np.full((48, 64, 3), 128, np.uint8), K=np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]]),
                     dist=np.zeros(5), timestamp=0.0, T_base_cam=np.eye(4))


def topics_of(path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open(path, "rb") as stream:
        for _, channel, _ in make_reader(stream).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def record_once(path, tree, services) -> weakref.ref:
    """A recording of a tree that does nothing, while the person is asked once, the camera takes a
    frame and the robot moves once; the recorder, weakly."""
    recorder = McapRecorder(path)
    recorder.start(tree, Context(clock=SteppedClock(), services=services))
    services["hri"].request("ready?", timeout=5.0)
    services["vision"].step()
    services["robot"].move_to([0.4, 0.1, 0.2], DOWN)
    recorder.stop(tree, tree.root.status)
    return weakref.ref(recorder)


def test_a_closed_recorder_leaves_no_listener_behind_and_a_second_recording_gets_each_message_once(tmp_path):
    (tmp_path / "idle.yaml").write_text("version: 1\nroot: Success\n")
    tree = load_tree(tmp_path / "idle.yaml")
    services = {"hri": HriChannel(SteppedClock()), "vision": VisionService(StillCamera()),
                "robot": Driver(plans_itself=True)}
    first = record_once(tmp_path / "first.mcap", tree, services)
    gc.collect()
    assert first() is None           # nothing the services hold refers to the closed recorder any more
    record_once(tmp_path / "second.mcap", tree, services)
    for name in ("first", "second"):
        counts = topics_of(tmp_path / f"{name}.mcap")
        assert counts["/hri"] == counts["/camera/wrist"] == counts["/vision/objects"] == 1, (name, counts)
        assert counts["/trajectory/planned"] == 1, (name, counts)


def test_a_move_to_through_the_drivers_execute_tells_each_listener_once_with_the_executed_trajectory():
    driver, heard = Driver(plans_itself=False), []
    driver.add_trajectory_listener(heard.append)
    motion = driver.move_to([0.4, 0.1, 0.2], DOWN)
    (planned,) = heard
    assert planned.motion is motion and len(planned.t) == len(planned.position) == 5   # execute's line
    assert planned.start.position.tolist() == [0.3, 0.0, 0.3]
    driver.remove_trajectory_listener(heard.append)
    driver.move_to([0.3, 0.0, 0.3], DOWN)
    assert len(heard) == 1


def test_a_failing_trajectory_listener_is_logged_and_the_started_motion_still_returned(caplog):
    driver, heard = Driver(plans_itself=True), []

    def broken(planned):
        raise RuntimeError("disk full")
    driver.add_trajectory_listener(broken)
    driver.add_trajectory_listener(heard.append)
    with caplog.at_level(logging.ERROR, logger="drivers.robot"):
        motion = driver.execute(SimpleNamespace(t=[0.0, 1.0], position=np.zeros((2, 3)), orientation=[DOWN, DOWN]))
    assert motion is driver.motions[-1] and len(heard) == 1   # the arm is moving: the command is not refused
    assert "trajectory listener failed on Driver's motion" in caplog.text and "disk full" in caplog.text



def test_a_robot_whose_state_cannot_be_read_runs_a_listened_command_untold():
    """Listening never changes what the robot does: without a state to start the path from, the command
    still runs (and is the one to fail or not), the listeners hear nothing."""
    driver, heard = Driver(plans_itself=True), []

    def silent():
        raise RobotError("robot state is 0.50 s old: driver silent")
    driver.state = silent
    driver.add_trajectory_listener(heard.append)
    assert driver.move_to([0.4, 0.1, 0.2], DOWN) is driver.motions[-1] and heard == []
