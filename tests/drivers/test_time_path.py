"""`drivers.execution.time_path`, the one timing policy of every driver: an exact path over the limits is
refused, a nominal one (`Fit`) is slowed uniformly to them, its shape kept; one within them keeps its
timing; a joint too fast for its limit slows the whole path as much as that joint needs."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers import kinematics
from drivers.execution import Fit, TcpTrajectory, check_trajectory, plan_move, time_path
from drivers.remote import _trajectory_args
from drivers.robot import Limits, TrajectoryRefused

LIMITS = Limits()
DOWN = np.array([1.0, 0.0, 0.0, 0.0])
HOME = kinematics.fk(kinematics.HOME)


def line(speed: float, fit: Fit | None) -> TcpTrajectory:
    """A straight line along x, from rest to rest (minimum jerk), peaking at `speed`."""
    t = np.linspace(0.0, 1.0, 101)
    s = 10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5
    x = 0.3 + speed / 1.875 * s
    return TcpTrajectory(t, np.c_[x, np.zeros_like(t), np.full_like(t, 0.3)], np.tile(DOWN, (len(t), 1)), fit=fit)


def test_an_exact_path_over_the_limits_is_refused_and_a_nominal_one_slowed_to_them():
    with pytest.raises(TrajectoryRefused, match="TCP speed .* exceeds the limit 0.3 m/s"):
        time_path(line(0.6, None), LIMITS, 0.01)
    path = line(0.6, Fit())
    timed = time_path(path, LIMITS, 0.01)
    check_trajectory(timed, LIMITS)
    speed = np.linalg.norm(np.diff(timed.position, axis=0), axis=1) / np.diff(timed.t)
    assert speed.max() <= LIMITS.max_tcp_speed and timed.duration >= 2.0            # slowed twice and a margin
    assert np.allclose(timed.position[[0, -1]], path.position[[0, -1]]) and np.allclose(timed.position[:, 1:], [0, 0.3])
    slow = time_path(line(0.6, Fit(speed=0.1)), LIMITS, 0.01)                       # the node's own speed
    assert (np.linalg.norm(np.diff(slow.position, axis=0), axis=1) / np.diff(slow.t)).max() <= 0.1


@pytest.mark.parametrize("dt", [0.01, 1 / 150])
def test_a_nominal_move_within_the_limits_keeps_its_timing(dt):
    """A MoveTo's plan (ruckig, at the limits) is only resampled: no margin slows it."""
    move = plan_move(HOME, (HOME[0] + [0.1, 0.1, 0.05], HOME[1]), LIMITS)
    timed = time_path(TcpTrajectory(move.t, move.position, move.orientation, fit=Fit()), LIMITS, dt)
    assert timed.duration == pytest.approx(move.duration, abs=dt)
    assert np.allclose(timed.position[-1], move.position[-1])


def test_a_wrist_turn_too_fast_for_a_joint_is_slowed_as_much_as_that_joint_needs():
    """What the MoveTo's retries at half and a quarter of the limits did, by the factor the joint needs."""
    turn = (Rotation.from_euler("y", 60, degrees=True) * Rotation.from_quat(HOME[1])).as_quat()
    move = plan_move(HOME, (HOME[0] + [-0.05, 0.1, 0.1], turn), LIMITS)
    with pytest.raises(TrajectoryRefused, match="joint. speed"):
        check_trajectory(time_path(move, LIMITS, 0.01), LIMITS, q_start=kinematics.HOME)
    timed = time_path(TcpTrajectory(move.t, move.position, move.orientation, fit=Fit()), LIMITS, 0.01,
                      q_start=kinematics.HOME)
    q = check_trajectory(timed, LIMITS, q_start=kinematics.HOME)
    fastest = (np.abs(np.diff(q, axis=0)) / np.diff(timed.t)[:, None]).max()
    assert LIMITS.max_joint_speed * 0.95 < fastest <= LIMITS.max_joint_speed * 1.05
    assert move.duration * 1.05 < timed.duration < move.duration * 1.5


@pytest.mark.parametrize("speed", [0, -0.1, float("nan"), "fast"])
def test_a_fit_s_speed_must_be_a_positive_number(speed):
    with pytest.raises(TrajectoryRefused, match="fit's speed"):
        Fit(speed=speed)


def test_the_fit_travels_over_the_bus():
    args = _trajectory_args(line(0.1, Fit(speed=0.1)))
    assert args["fit"] == {"speed": 0.1, "acc": None} and "fit" not in _trajectory_args(line(0.1, None))
