"""Kinematics, checks, the simulated cell and the recorder."""

import csv

import mujoco
import numpy as np
import pytest
from scipy.interpolate import interp1d

from drivers import Limits, TrajectoryRefused, check_trajectory, kinematics, plan_move
from drivers.execution import TcpTrajectory
from drivers.recorder import record_sim
from drivers.sim import SimCell, SimRobot, load_model

DOWN = np.array([1.0, 0, 0, 0])


@pytest.fixture(scope="module")
def cell():
    return SimCell()


@pytest.fixture
def robot(cell):
    cell.reset()
    for_cell = [c for c in cell._controllers if isinstance(c, SimRobot)]
    r = for_cell[0] if for_cell else SimRobot(cell)
    r.reset()
    return r


def run(cell, motion):
    while motion.running:
        cell.step(0.05)
    return motion


def test_fk_at_zero_joints():
    np.testing.assert_allclose(kinematics.flange(np.zeros(6)), [0.207, 0, 0.112], atol=1e-9)
    np.testing.assert_allclose(kinematics.fk(np.zeros(6))[0], [0.207, 0, -0.060], atol=1e-9)


def test_fk_matches_the_mjcf():
    m = load_model("xarm6")
    d = mujoco.MjData(m)
    for q in np.random.default_rng(0).uniform(-2, 2, (5, 6)):
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.site("tcp").xpos, kinematics.fk(q)[0], atol=1e-9)


def test_ik_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = kinematics.HOME + rng.uniform(-0.4, 0.4, 6)
        p, o = kinematics.fk(q)
        p2, o2 = kinematics.fk(kinematics.ik(p, o, kinematics.HOME))
        np.testing.assert_allclose(p2, p, atol=2e-4)
        assert abs(np.dot(o2, o)) > 1 - 1e-6


def test_unreachable_pose_refused():
    with pytest.raises(TrajectoryRefused, match="no joint solution"):
        kinematics.ik([1.5, 0, 0.3], DOWN)


def test_limit_violations_refused_and_nothing_moves(cell, robot):
    p, o = robot.commanded_pose()
    before = cell.data.qpos[:6].copy()
    with pytest.raises(TrajectoryRefused, match="workspace"):
        robot.move_to(p + [0, 0, 0.6], o)
    fast = plan_move((p, o), (p + [0.1, 0, 0], o), Limits())
    with pytest.raises(TrajectoryRefused, match="TCP speed"):
        robot.execute(TcpTrajectory(fast.t / 3, fast.position, fast.orientation))
    with pytest.raises(TrajectoryRefused, match="starts"):
        robot.execute(plan_move((p + [0.05, 0, 0], o), (p + [0.1, 0, 0], o), Limits()))
    cell.step(0.2)
    np.testing.assert_allclose(cell.data.qpos[:6], before, atol=1e-3)
    assert not robot.state().moving


def test_a_prepared_trajectory_starts_as_checked_and_a_stale_one_is_checked_again(cell, robot):
    p0, o0 = robot.commanded_pose()
    there = plan_move((p0, o0), (p0 + [0.0, 0.08, 0.0], o0), robot.limits)
    prepared = robot.prepare(there)            # checked and solved; nothing moves
    cell.step(0.2)
    assert not robot.state().moving
    run(cell, prepared.start())
    np.testing.assert_allclose(robot.commanded_pose()[0], p0 + [0.0, 0.08, 0.0], atol=1e-6)
    back = robot.prepare(plan_move(robot.commanded_pose(), (p0, o0), robot.limits))
    run(cell, robot.move_to(p0 + [0.0, 0.08, 0.05], o0))   # the arm is commanded elsewhere meanwhile
    with pytest.raises(TrajectoryRefused, match="from the current TCP pose"):
        back.start()                           # its start is no longer where the arm is: refused
    assert not robot.state().moving


def test_singularity_refused():
    q = kinematics.HOME.copy()
    q[4] = 0.02
    p, o = kinematics.fk(q)
    with pytest.raises(TrajectoryRefused, match="wrist singularity"):
        check_trajectory(TcpTrajectory(np.array([0, 0.1]), np.stack([p, p]), np.stack([o, o])), Limits(), q)


def test_tracking_within_5mm(cell, robot):
    p, o = robot.commanded_pose()
    motion = robot.move_to(p + [0.12, -0.1, -0.1], o)
    seg = robot._segment
    run(cell, motion)
    h = np.array(motion.history)
    desired = interp1d(seg["path"].t + seg["t0"], seg["path"].position, axis=0, bounds_error=False,
                       fill_value=(seg["path"].position[0], seg["path"].position[-1]))(h[:, 0])
    assert motion.status == "done"
    assert np.linalg.norm(desired - h[:, 1:], axis=1).max() < 0.005


def test_stop_decelerates(cell, robot):
    p, o = robot.commanded_pose()
    motion = robot.move_to(p + [0.2, -0.2, 0], o)
    cell.step(0.6)
    robot.stop()
    assert motion.status == "stopped"
    pos = []
    for _ in range(60):
        cell.step(0.01)
        pos.append(robot.state().position.copy())
    v = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.01
    assert v[0] > 0.1            # still moving right after stop(): no jump to rest
    assert v[-1] < 0.005 and not robot.state().moving
    assert np.all(np.abs(np.diff(v)) / 0.01 < Limits().max_tcp_acc * 2)


@pytest.mark.slow
def test_friction_grasp_holds_through_fast_move(cell, robot):
    cube = cell.object_pose("red_cube")[0]
    run(cell, robot.move_to(cube + [0, 0, 0.1], DOWN))
    run(cell, robot.move_to(cube, DOWN, speed=0.1))
    run(cell, robot.gripper(0))
    assert cell.held() == "red_cube"
    run(cell, robot.move_to(cube + [0.2, 0.25, 0.2], DOWN))
    cell.step(0.3)
    assert cell.held() == "red_cube"
    assert np.linalg.norm(cell.object_pose("red_cube")[0] - robot.state().position) < 0.01


@pytest.mark.slow
def test_pour_only_when_uncapped(tmp_path):
    written = record_sim("pour", tmp_path, count=1, seed=0, log=lambda _m: None)
    assert written
    capped = SimCell()
    capped.reset(0)
    bottle = capped.model.body("bottle_a")
    adr = capped.model.jnt_qposadr[bottle.jntadr[0]]
    capped.data.qpos[adr:adr + 7] = [0.45, 0.1, 0.25, 0, 1, 0, 0]   # upside down above the glass, cap on
    capped.step(0.5)
    assert capped.in_glass == 0 and capped.spilled == 0 and capped.remaining("bottle_a") == 30


@pytest.mark.slow
def test_recorded_csv_loads_back(tmp_path):
    path = record_sim("pick", tmp_path, count=1, seed=3, log=lambda _m: None)[0]
    with open(path) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]
    data = np.array(rows[1:], dtype=float)
    assert np.all(np.diff(data[:, 0]) > 0)
    np.testing.assert_allclose(np.linalg.norm(data[:, 4:8], axis=1), 1, atol=1e-5)
    assert data[0, 8] > 800 and data[-1, 8] < 500       # opened at the start, closed on the cube at the end
    assert not list(tmp_path.glob(".*.tmp"))
