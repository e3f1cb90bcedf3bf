"""Property: a number on the bus that is NaN, an infinity, or beyond what a float holds is refused with a
message saying so, and a huge finite one in a command is refused by the driver; neither reaches the arm,
and the driver's serving loop goes on publishing (issue 15, item 2).

The payloads are raw JSON text (zenoh carries bytes: `NaN`, `Infinity`, `1e999` and 400-digit integers
are all a sender needs to type), decoded by the real path: `messages.read` for subscribers, and a query on
the driver's command key answered by a `RobotServer` over the simulated arm, whose own checks refuse what
decoding lets through."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bt_runtime.bus import messages
from bt_runtime.bus.session import LocalBus
from drivers.remote import RobotServer
from drivers.sim import CONTROL_DT, SimCell, SimRobot

NOT_A_FLOAT = ["NaN", "Infinity", "-Infinity", "1e999", "-2.5e400", "1" + "0" * 400, "-" + "9" * 309,
               str(2**64)]
HUGE = [1e308, -1e308, 1.7e308, 1e200, -1e30, 10**30]
HOLE = "\x00hole\x00"  # where the hostile number goes in a template


def leaves(value, path=()):
    """The paths of every number in a nested JSON value."""
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in leaves(v, (*path, k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in leaves(v, (*path, i))]
    return [path] if isinstance(value, (int, float)) and not isinstance(value, bool) else []


def punched(template: dict, path: tuple, number: str) -> bytes:
    """`template` as JSON text with the number at `path` replaced by the text `number`."""
    msg = json.loads(json.dumps(template))
    node = msg
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = HOLE
    return json.dumps(msg).replace(json.dumps(HOLE), number).encode()


STATE = {"v": 1, "kind": "state", "time": 1.5, "joints": [0.1] * 6, "position": [0.3, 0.0, 0.3],
         "orientation": [0.0, 0.0, 0.0, 1.0], "gripper": 850, "moving": False, "error_code": 0}
MESSAGES = [STATE,
            {"v": 1, "kind": "objects", "time": 2.0, "objects": [{"name": "cube", "position": [0.4, 0.1, 0.02],
                                                                  "quaternion": [0, 0, 0, 1]}]},
            {"v": 1, "kind": "heartbeat", "client": "r", "time": 3.0, "lease": "x"},
            {"v": 1, "kind": "hri.request", "id": "q", "prompt": "ok?", "deadline": 1e9},
            {"v": 1, "kind": "status", "tree": "t", "seq": 1, "tick": 3, "time": 0.1, "root": "RUNNING",
             "nodes": [], "status": [], "feedback": {}, "blackboard": {"x": 1.0}, "stats": {"ticks": 3}}]
LEAVES = [(msg, path) for msg in MESSAGES for path in leaves(msg) if path != ("v",)]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(LEAVES), st.sampled_from(NOT_A_FLOAT))
def test_a_message_holding_a_number_no_float_holds_is_dropped_with_its_reason(leaf, number):
    msg, path = leaf
    payload = punched(msg, path, number)
    assert messages.read(json.dumps(msg), "k") is not None  # the template itself is valid
    got, why = messages.read_explained(payload, "test/hostile")  # the subscribers' path: never raises
    assert got is None
    assert "finite" in why or "out of range" in why, why


class Driver:
    """A RobotServer over the simulated arm on a LocalBus, the states it published, and a lease on it."""

    def __init__(self):
        self.cell = SimCell()
        self.robot = SimRobot(self.cell)
        self.bus = LocalBus()
        self.server = RobotServer(self.robot, self.bus, watchdog_s=60.0)
        self.states: list[dict] = []
        self.bus.subscribe(self.bus.keys.state, self.states.append, kind="state")
        self.lease = self.bus.query(self.bus.keys.command, messages.message(
            "command", client="prop", op="acquire", args={}), kind="reply")[0]["result"]["lease"]

    def __repr__(self) -> str:
        return "Driver()"


@pytest.fixture(scope="module")
def driver():
    served = Driver()
    yield served
    served.cell.close()


def commands(robot: SimRobot) -> list[dict]:
    """Valid commands from where the arm is: a small move, a half-second trajectory, the gripper."""
    p, o = robot.state().position, robot.state().orientation.tolist()
    goal = (p + [0.02, 0.0, 0.0]).tolist()
    s = np.linspace(0.0, 1.0, 11)
    path = p + np.outer(3 * s**2 - 2 * s**3, [0.01, 0.0, 0.0])  # 10 mm in 1 s, rest to rest
    return [{"op": "move_to", "args": {"position": goal, "orientation": o, "speed": 0.1, "acc": 0.5}},
            {"op": "execute", "args": {"t": s.tolist(), "position": path.tolist(), "orientation": [o] * 11,
                                       "gripper": [850.0] * 11}},
            {"op": "gripper", "args": {"position": 400}}]


def send(bus, lease: str, command: dict, path: tuple, number: str) -> dict:
    template = {"v": 1, "kind": "command", "client": "prop", "lease": lease, **command}
    return bus.query(bus.keys.command, punched(template, ("args", *path), number), kind="reply")[0]


def assert_the_arm_was_not_commanded(cell, robot, server, states) -> None:
    before = len(states)
    for _ in range(3):
        cell.step(CONTROL_DT)
        server.poll()  # the serving loop: must not raise
    assert not robot.state().moving
    assert len(states) == before + 3 and np.all(np.isfinite(states[-1]["position"]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 2), st.data(), st.sampled_from(NOT_A_FLOAT))
def test_a_command_holding_a_number_no_float_holds_is_refused_before_the_driver(driver, which, data, number):
    cell, robot, bus, server, states, lease = (driver.cell, driver.robot, driver.bus, driver.server, driver.states,
                                               driver.lease)
    command = commands(robot)[which]
    path = data.draw(st.sampled_from(leaves(command["args"])))
    reply = send(bus, lease, command, path, number)
    assert reply["ok"] is False
    assert reply["error"].startswith("malformed command on cobot/xarm6/driver/command: not JSON: ")
    assert "finite" in reply["error"] or "out of range" in reply["error"], reply["error"]
    assert_the_arm_was_not_commanded(cell, robot, server, states)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 2), st.data(), st.sampled_from(HUGE))
def test_a_command_holding_a_huge_number_is_refused_by_the_driver(driver, which, data, number):
    """Positions off the workspace, times past the longest motion, a gripper beyond 0..850: every one
    refused. Not drawn: orientations (a quaternion is normalised, so [0, 0, 0, -1e30] is a legal
    orientation, and one whose norm overflows is refused as a zero quaternion), and a huge positive speed or
    acceleration (legal: the arm's limits cap it; drawn negative instead)."""
    cell, robot, bus, server, states, lease = (driver.cell, driver.robot, driver.bus, driver.server, driver.states,
                                               driver.lease)
    command = commands(robot)[which]
    path = data.draw(st.sampled_from([p for p in leaves(command["args"]) if p[0] != "orientation"]))
    if path[0] in ("speed", "acc"):
        number = -abs(number)
    reply = send(bus, lease, command, path, repr(number))
    assert reply["ok"] is False, (command["op"], path, number)
    assert reply["error"], reply  # the driver's refusal, or decoding's for an integer past 2**63
    assert_the_arm_was_not_commanded(cell, robot, server, states)


def test_the_valid_commands_of_the_properties_are_run(driver):
    """The templates are commands the driver runs: the refusals above come from the hostile number alone."""
    cell, robot, bus, server, states, lease = (driver.cell, driver.robot, driver.bus, driver.server, driver.states,
                                               driver.lease)
    for which in range(3):
        command = commands(robot)[which]  # from where the last one left the arm
        message = {"v": 1, "kind": "command", "client": "prop", "lease": lease, **command}
        reply = bus.query(bus.keys.command, message, kind="reply")[0]
        assert reply["ok"], reply
        for _ in range(300):  # up to 3 s of simulated time, to rest
            cell.step(CONTROL_DT)
            server.poll()
            if not robot.state().moving and states[-1]["motions"][reply["result"]["motion"]]["status"] != "running":
                break
        assert states[-1]["motions"][reply["result"]["motion"]]["status"] == "done", command["op"]


def test_a_move_to_a_target_beyond_float_range_is_refused_by_name(driver):
    """A target 1e308 away made the planner divide by zero (an unanswered query, a traceback)."""
    o = driver.robot.state().orientation.tolist()
    command = {"op": "move_to", "args": {"position": [1e308, -1e308, 0.3], "orientation": o}}
    reply = send(driver.bus, driver.lease, command, ("position", 2), "0.3")
    assert reply["ok"] is False and reply["error_type"] == "TrajectoryRefused"
    assert "is not a finite distance away" in reply["error"]
