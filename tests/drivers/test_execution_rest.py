"""The arm rests before and after every trajectory: the check counts the steps from and to rest, and
retime brings a path that starts or ends at speed (a skill's part ending at the gripper event) from and
to rest along the same path (found by tests/drivers/test_limits_property.py: 12.9 m/s^2 commanded)."""

import numpy as np
import pytest

from drivers.execution import TcpTrajectory, check_trajectory, retime, stop_path
from drivers.robot import Limits, TrajectoryRefused

LIMITS = Limits()
DOWN = np.array([1.0, 0.0, 0.0, 0.0])


def line(speed: float, seconds: float = 1.0) -> TcpTrajectory:
    """A straight line along x at constant `speed`, sampled every 10 ms: at speed at both ends."""
    t = np.arange(0.0, seconds, 0.01)
    return TcpTrajectory(t, np.c_[0.3 + speed * t, np.zeros_like(t), np.full_like(t, 0.3)], np.tile(DOWN, (len(t), 1)))


def test_a_trajectory_at_speed_at_its_ends_is_refused_naming_the_rest():
    with pytest.raises(TrajectoryRefused, match=r"TCP acceleration 20.000 m/s\^2 at sample 0 .* rests before"):
        check_trajectory(line(0.2), LIMITS)


@pytest.mark.parametrize("speed", [0.05, 0.2, 0.3])
def test_retime_brings_it_from_and_to_rest_along_the_same_path(speed):
    path = line(speed)
    dense = retime(path, LIMITS)
    check_trajectory(dense, LIMITS)                                       # every step within the limits
    assert dense.position[0] == pytest.approx(path.position[0]) and dense.position[-1] == pytest.approx(path.position[-1])
    assert np.allclose(dense.position[:, 1:], path.position[0, 1:])       # still on the line
    assert np.all(np.diff(dense.position[:, 0]) >= 0)                     # never backwards
    first, last = np.diff(dense.position[:2, 0]) / 0.01, np.diff(dense.position[-2:, 0]) / 0.01
    assert first < 0.01 and last < 0.01                                   # starts and ends at rest
    assert dense.duration - path.duration < 4 * speed / LIMITS.max_tcp_acc   # the ramps cost about 1.9 v/a


def test_a_rest_to_rest_path_keeps_its_timing():
    t = np.linspace(0.0, 2.0, 201)
    s = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5
    path = TcpTrajectory(t, np.c_[0.3 + 0.1 * s, np.zeros_like(t), np.full_like(t, 0.3)], np.tile(DOWN, (len(t), 1)))
    dense = retime(path, LIMITS)
    assert dense.duration == pytest.approx(2.0) and np.allclose(dense.position, path.position, atol=1e-9)


def test_a_stop_brakes_the_tcp_as_fast_as_its_own_limits_allow_while_the_wrist_turns():
    """Synchronised with a wrist still turning (ruckig's default), the linear stop from 0.3 m/s ran 29 mm
    instead of about 10: every stop (the driver's, the emulated controller's) is a stopping distance."""
    limits = Limits(max_tcp_acc=6.0, max_tcp_jerk=300.0, max_angular_acc=30.0)
    turning = stop_path(np.zeros(3), [0, 0, 0, 1.0], [0.3, 0.0, 0.0], [0.0, 0.0, 1.7], limits, dt=0.001)
    straight = stop_path(np.zeros(3), [0, 0, 0, 1.0], [0.3, 0.0, 0.0], np.zeros(3), limits, dt=0.001)
    assert turning.position[-1][0] == pytest.approx(straight.position[-1][0], abs=1e-4)
    assert straight.position[-1][0] < 0.3 ** 2 / (2 * 6.0) + 0.3 * 6.0 / 300.0   # v^2/2a plus the jerk ramp
