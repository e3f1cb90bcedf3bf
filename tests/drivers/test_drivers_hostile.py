"""Commands no driver may take however they arrive (the red-team sweep's D7, D8, D9, D10, A23, A24): each is
refused before any planning or sampling, in milliseconds."""

from __future__ import annotations

import time

import numpy as np
import pytest

from drivers import Limits, TrajectoryRefused, plan_move
from drivers.execution import MAX_DURATION_S, TcpTrajectory, as_path, retime
from drivers.sim import SimCell, SimRobot

DOWN = np.array([1.0, 0, 0, 0])
START = (np.array([0.4, 0.0, 0.3]), DOWN)
GOAL = (np.array([0.45, 0.0, 0.3]), DOWN)


def refused_quickly(call, match: str) -> None:
    """Refused within 0.1 s of this thread's CPU (wall time on a loaded machine includes waiting for a core;
    sampling what is refused would take seconds of CPU)."""
    started = time.thread_time()
    with pytest.raises(TrajectoryRefused, match=match):
        call()
    assert time.thread_time() - started < 0.1


@pytest.mark.parametrize("speed, acc, match", [
    (1e-7, None, "would last .* more than the 60 s"), (None, 1e-9, "would last"),
    (0, None, "speed 0 must be a positive number"), (None, 0, "acceleration 0 must be"),
    (float("nan"), None, "speed nan must be"), (float("inf"), None, "speed inf must be")])
def test_absurd_move_speeds_are_refused_before_planning(speed, acc, match):
    refused_quickly(lambda: plan_move(START, GOAL, Limits(), speed, acc), match)


def test_a_slow_but_sane_move_is_planned():
    path = plan_move(START, GOAL, Limits(), speed=0.005)
    assert 10 < path.duration < MAX_DURATION_S


def test_a_long_or_huge_trajectory_is_refused_before_sampling():
    p, o = np.array([START[0]] * 2), np.array([DOWN] * 2)
    refused_quickly(lambda: as_path(TcpTrajectory(np.array([0.0, 1e4]), p, o)), "would last 1e\\+04 s")
    n = 200_000
    refused_quickly(lambda: as_path(TcpTrajectory(np.arange(n) * 1e-4, np.repeat(p[:1], n, 0), np.repeat(o[:1], n, 0))),
                    "200000 sample")
    fast = TcpTrajectory(np.array([0.0, 1e-3]), np.array([[0.3, 0, 0.3], [1e4, 0, 0.3]]), o)  # 1e7 m/s, slowed: 1e4 s
    refused_quickly(lambda: retime(fast, Limits()), "slowed to the limits would last")


@pytest.mark.parametrize("value", [np.nan, 1e6, -5])
def test_a_gripper_column_out_of_range_is_refused(value):
    p, o = np.array([START[0]] * 2), np.array([DOWN] * 2)
    refused_quickly(lambda: as_path(TcpTrajectory(np.array([0.0, 1.0]), p, o, np.array([850.0, value]))), "gripper")


@pytest.fixture(scope="module")
def sim():
    cell = SimCell()
    yield cell, SimRobot(cell)
    cell.close()


def test_stopping_at_rest_holds_the_arm(sim):
    """D7: a stationary trajectory stopped at once (stop_path gives one sample) crashed SimRobot.control."""
    cell, robot = sim
    cell.reset()
    p, o = robot.commanded_pose()
    motion = robot.execute(TcpTrajectory(np.array([0.0, 1.0, 2.0]), np.array([p] * 3), np.array([o] * 3)))
    robot.stop()
    assert motion.status == "stopped"
    cell.step(0.2)
    assert not robot.state().moving
    np.testing.assert_allclose(robot.commanded_pose()[0], p, atol=1e-6)
    again = robot.move_to(p + [0.02, 0, 0], o)  # and the arm still takes commands
    while again.running:
        cell.step(0.05)
    assert again.status == "done"


@pytest.mark.parametrize("move, status, message", [
    ("speed: 0.0000001", 1, "would last"),  # A23: froze the runner in planning past Timeout and --time-limit
    ("speed: 0, acc: 0", 2, "'acc' must be more than 0")])  # A24: 0 meant "the robot's full limit"; now refused as written
def test_a_tree_asking_for_an_absurd_move_fails_at_once(tmp_path, capsys, move, status, message):
    from bt_runtime.cli.main import main

    tree = tmp_path / "slow.yaml"
    tree.write_text("version: 1\nroot:\n  Timeout:\n    seconds: 5\n    child:\n      MoveTo: {pose: {position: "
                    f"[0.45, 0.05, 0.25], orientation: [1, 0, 0, 0]}}, {move}}}\n")
    log = tmp_path / "run.jsonl"
    started = time.perf_counter()
    assert main(["run", str(tree), "--time-limit", "10", "--log", str(log)]) == status
    assert time.perf_counter() - started < 30  # most of it MuJoCo's start
    err = capsys.readouterr().err
    assert message in (log.read_text() if status == 1 else err)
    assert "Traceback" not in err
