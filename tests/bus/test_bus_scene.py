"""A trajectory sent over the bus carries the cell as the runner knows it, and the served (simulated) driver
checks the motion against it: one through a located bottle is refused naming it, before anything moves."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from bt_runtime.bus.session import LocalBus
from bt_runtime.core.backend import make_backend
from drivers import scene_check
from drivers.execution import TcpTrajectory
from drivers.remote import RemoteRobot, RobotServer
from drivers.robot import TrajectoryRefused
from drivers.scene_check import Obstacle, Scene


@pytest.fixture
def served_sim():
    backend = make_backend("sim", {"seed": 1, "headless": True})
    robot = backend.services["robot"]
    bus = LocalBus()
    server = RobotServer(robot, bus, 0.5)
    stop = threading.Event()

    def loop():
        while not stop.wait(0.01):
            with server.lock:
                backend.clock.wait(0.01)
            server.poll()
    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    yield bus, robot
    stop.set()
    thread.join()
    backend.close()


def sideways(robot, scene: Scene | None) -> TcpTrajectory:
    """10 cm along y from where the arm is, in 2 s, orientation kept."""
    state = robot.state()
    t = np.linspace(0.0, 2.0, 201)
    s = 0.5 - 0.5 * np.cos(np.pi * t / 2.0)
    position = state.position + np.outer(s, [0.0, 0.10, 0.0])
    return TcpTrajectory(t, position, np.tile(state.orientation, (len(t), 1)), None, scene)


def test_a_motion_through_a_located_bottle_is_refused_by_the_served_driver(served_sim):
    bus, robot = served_sim
    remote = RemoteRobot(bus)
    try:
        before = robot.state().joints.copy()
        tcp = robot.state().position
        bottle = Obstacle("bottle_a", "cylinder", 0.06, 0.2, tcp + [0.0, 0.05, 0.0], np.array([0, 0, 0, 1.0]))
        with pytest.raises(TrajectoryRefused, match=r"bottle_a at \[.*\] mm in the base frame"):
            remote.execute(sideways(robot, Scene((bottle,))))
        np.testing.assert_array_equal(robot.state().joints, before)   # nothing moved
        far = Obstacle("bottle_a", "cylinder", 0.06, 0.2, tcp + [0.3, 0.3, -0.1], np.array([0, 0, 0, 1.0]))
        motion = remote.execute(sideways(robot, Scene((far,))))
        assert motion.status in ("running", "done")
    finally:
        remote.close()


@pytest.mark.parametrize("data, message", [
    ({"obstacles": [{"name": "x", "shape": "cone", "width": 0.1, "height": 0.1, "position": [0, 0, 0],
                     "orientation": [0, 0, 0, 1]}]}, "shape must be box or cylinder"),
    ({"obstacles": [{"name": "x", "shape": "box", "width": float("nan"), "height": 0.1, "position": [0, 0, 0],
                     "orientation": [0, 0, 0, 1]}]}, "width must be a finite number"),
    ({"obstacles": [{"name": "x", "shape": "box", "width": 0.1, "height": 0.1, "position": [0, 0],
                     "orientation": [0, 0, 0, 1]}]}, "position must be a list of 3 numbers"),
    ({"obstacles": [{"name": "x", "shape": "box", "width": 0.1, "height": 0.1, "position": [0, 0, 0],
                     "orientation": [0, 0, 0, 2]}]}, "unit quaternion"),
    ({"obstacles": [{}] * 65}, "at most 64 obstacles"),
])
def test_a_malformed_scene_from_the_bus_is_refused_saying_what(data, message):
    with pytest.raises(ValueError, match=message):
        scene_check.from_message(data)


def test_a_scene_survives_the_message():
    held = Obstacle("glass", "cylinder", 0.07, 0.1, np.array([0, 0, 0.05]), np.array([0, 0, 0, 1.0]))
    box = Obstacle("tray", "box", 0.25, 0.01, np.array([0.5, -0.1, 0.005]), np.array([0, 0, 0.3826834, 0.9238795]), 0.15)
    scene = scene_check.from_message(scene_check.to_message(Scene((box,), held, 600.0)))
    assert scene.names() == ["tray"] and scene.held.name == "glass" and scene.gripper == 600.0
    assert scene.obstacles[0].size == (0.25, 0.15, 0.01)
