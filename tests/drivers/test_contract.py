"""One contract for every `drivers.Robot`: the MuJoCo SimRobot, and the XArmRobot on the real xarm-python-sdk
against the emulated controller.

Time passes differently: the simulation moves only when its cell is stepped, the emulated xArm in wall time.
Each subject therefore brings `advance(seconds)`; the tests are otherwise identical.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from py_trees.common import Status
from scipy.spatial.transform import Rotation
from xarm_emulated import emulated

from drivers import kinematics
from drivers.execution import TcpTrajectory
from drivers.robot import Motion, Robot, RobotError, TrajectoryRefused
from drivers.sim import SimCell, SimRobot

STEP = 0.01


@dataclass
class Subject:
    robot: Robot
    advance: Callable[[float], None]

    def until(self, done: Callable[[], bool], timeout: float) -> None:
        waited = 0.0
        while not done():
            assert waited < timeout, f"not done after {timeout} s"
            self.advance(STEP)
            waited += STEP

    def finish(self, motion: Motion, timeout: float = 5.0) -> Motion:
        self.until(lambda: not motion.running, timeout)
        return motion

    def rest(self, timeout: float = 3.0) -> None:
        self.until(lambda: not self.robot.state().moving, timeout)


@pytest.fixture(scope="module")
def sim():
    cell = SimCell()
    yield cell, SimRobot(cell)
    cell.close()


@pytest.fixture(params=["sim", pytest.param("xarm-emulated", marks=pytest.mark.slow)])  # the emulator runs in real time
def subject(request):
    if request.param == "sim":
        cell, robot = request.getfixturevalue("sim")
        cell.reset()                  # also resets the robot (a controller of the cell)
        yield Subject(robot, cell.step)
        return
    with emulated() as (_, robot):
        yield Subject(robot, time.sleep)


def test_state_has_si_shapes_consistent_with_the_kinematics(subject):
    state = subject.robot.state()
    assert state.joints.shape == (6,) and state.position.shape == (3,) and state.orientation.shape == (4,)
    assert np.linalg.norm(state.orientation) == pytest.approx(1.0)
    assert 0.0 <= state.gripper <= 850.0
    assert state.error is None and state.error_code == 0 and not state.moving
    p, q = kinematics.fk(state.joints)
    assert np.linalg.norm(p - state.position) < 2e-3            # metres, not millimetres
    assert (Rotation.from_quat(q).inv() * Rotation.from_quat(state.orientation)).magnitude() < 0.01
    lo, hi = np.array(subject.robot.limits.workspace_min), np.array(subject.robot.limits.workspace_max)
    assert np.all(lo <= state.position) and np.all(state.position <= hi)
    t0 = state.time
    subject.advance(0.05)
    assert subject.robot.state().time > t0


def test_execute_returns_a_running_motion_that_completes(subject):
    start = subject.robot.state()
    goal = start.position + [0.06, -0.04, 0.03]
    motion = subject.robot.move_to(goal, start.orientation)
    assert motion.status == "running" and motion.progress < 0.5 and motion.duration > 0.1
    assert subject.robot.state().moving
    subject.finish(motion)
    assert motion.status == "done" and motion.progress == 1.0 and motion.error is None
    subject.rest()
    end = subject.robot.state()
    assert np.linalg.norm(end.position - goal) < 5e-3
    assert (Rotation.from_quat(end.orientation).inv() * Rotation.from_quat(start.orientation)).magnitude() < 0.02


def test_limit_violations_are_refused_and_nothing_moves(subject):
    robot = subject.robot
    start = robot.state()
    outside = start.position.copy()
    outside[0] = robot.limits.workspace_max[0] + 0.05
    with pytest.raises(TrajectoryRefused):
        robot.move_to(outside, start.orientation)
    t = np.linspace(0.0, 0.1, 11)
    too_fast = TcpTrajectory(t, start.position + (t / 0.1)[:, None] * [0.1, 0.0, 0.0], np.tile(start.orientation, (11, 1)))
    with pytest.raises(TrajectoryRefused, match="speed"):
        robot.execute(too_fast)
    subject.advance(0.2)
    now = robot.state()
    assert not now.moving and np.linalg.norm(now.position - start.position) < 1e-3


def test_a_second_command_while_moving_is_refused(subject):
    start = subject.robot.state()
    motion = subject.robot.move_to(start.position + [0.1, 0.0, 0.0], start.orientation)
    subject.advance(0.1)
    with pytest.raises(RobotError, match="moving"):
        subject.robot.move_to(start.position, start.orientation)
    subject.finish(motion)
    assert motion.status == "done"


def test_stop_decelerates_to_rest(subject):
    robot = subject.robot
    start = robot.state()
    motion = robot.move_to(start.position + [0.2, 0.0, 0.0], start.orientation)
    samples = []
    while motion.progress < 0.45 and motion.running:     # a motion that ended early fails below, not hangs
        subject.advance(STEP)
        samples.append((robot.state().time, robot.state().position[0]))
    assert motion.running, motion.error
    t1, x1 = samples[-1]                                  # the last 0.1 s, cruising (by time: a loaded
    t0, x0 = next((s for s in reversed(samples) if s[0] <= t1 - 0.1), samples[0])   # machine samples less often)
    v = (x1 - x0) / (t1 - t0)
    robot.stop()
    assert motion.status == "stopped"
    subject.rest()
    x_rest = robot.state().position[0]
    subject.advance(0.1)
    assert abs(robot.state().position[0] - x_rest) < 5e-4                  # at rest
    a_max = robot.limits.max_tcp_acc
    assert v > 0.15                                                        # it was moving fast (cruise 0.3)
    assert x_rest - x1 > 0.8 * v ** 2 / (2 * a_max)                        # braked, no harder than allowed
    assert x_rest < start.position[0] + 0.2 - 0.01                         # and short of the goal


def test_gripper_commands_return_at_once_and_complete(subject):
    robot = subject.robot
    motion = robot.gripper(400)
    assert motion.running
    subject.finish(motion, timeout=3.0)
    assert motion.status == "done"
    assert abs(robot.state().gripper - 400) < 25
    for bad in (-5, 900):
        with pytest.raises(RobotError, match="gripper"):
            robot.gripper(bad)


def test_a_skill_starting_3_mm_off_the_arm_moves_to_its_start_first(subject, tmp_path_factory):
    """One start tolerance (`Limits.start_tolerance`) for every driver, asked by the Skill node through
    `Robot.starts_near`: a motion starting 3 mm from the arm gets its move to the start on the simulated arm
    as on the xArm (with the skill's own 5 mm, the sim ran it from there and the xArm refused it)."""
    from bt_runtime.core.context import Context
    from bt_runtime.tree.loader import load_tree
    from skills.library import SkillLibrary

    robot = subject.robot
    here, down = robot.commanded_pose()
    start = here + [0.003, 0.0, 0.0]
    assert not robot.starts_near(start, down) and robot.starts_near(here + [0.001, 0.0, 0.0], down)
    library = SkillLibrary(tmp_path_factory.mktemp("models"), Path(__file__).resolve().parents[2] / "data" / "demos")
    path = tmp_path_factory.mktemp("tree") / "tree.yaml"
    pose = {"position": start.tolist(), "orientation": down.tolist()}
    goal = {"position": (here + [0.05, 0.0, -0.08]).tolist(), "orientation": down.tolist()}
    path.write_text(f"version: 1\nroot:\n  Skill: {{skill: pick, start: {pose}, goal: {goal}}}\n")
    planned = []
    robot.add_trajectory_listener(planned.append)
    tree = load_tree(path, {}, Context(services={"robot": robot, "skills": library}))
    try:
        for _ in range(1500):
            tree.tick()
            if tree.root.status != Status.RUNNING:
                break
            subject.advance(0.02)
    finally:
        robot.remove_trajectory_listener(planned.append)
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
    to_start, skill = planned[0], planned[1]
    assert np.linalg.norm(to_start.position[-1] - start) < 1e-6 and np.linalg.norm(skill.position[0] - start) < 1e-6
