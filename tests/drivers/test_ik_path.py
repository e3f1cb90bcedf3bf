"""kinematics.ik_path: the joint path of a whole trajectory, as the sample-by-sample warm-started ik gives it."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers import Limits, TrajectoryRefused, check_trajectory, kinematics
from drivers.execution import TcpTrajectory


def wavy(seconds: float, dt: float = 0.01):
    """A smooth path around HOME moving in all six dimensions."""
    t = np.arange(0.0, seconds, dt)
    p0, o0 = kinematics.fk(kinematics.HOME)
    position = p0 + np.stack([0.08 * np.sin(0.5 * t), 0.1 * np.sin(0.7 * t), 0.05 * np.sin(2 * t)], axis=1)
    turn = Rotation.from_rotvec(np.stack([0.3 * np.sin(0.6 * t), 0.2 * np.sin(0.4 * t), 0.5 * np.sin(0.3 * t)], axis=1))
    return t, position, (turn * Rotation.from_quat(o0)).as_quat()


def sequential(position, orientation, q_start):
    q, q_prev = np.empty((len(position), 6)), q_start
    for i in range(len(position)):
        q[i] = q_prev = kinematics.ik(position[i], orientation[i], q_prev)
    return q


def test_ik_path_is_the_warm_started_chain():
    _, position, orientation = wavy(6.0)
    q = kinematics.ik_path(position, orientation, kinematics.HOME)
    np.testing.assert_allclose(q, sequential(position, orientation, kinematics.HOME), atol=3e-3)
    for i in range(0, len(q), 37):
        p, o = kinematics.fk(q[i])
        assert np.linalg.norm(p - position[i]) < 1e-4
        assert abs(np.dot(o, orientation[i])) > 1 - 1e-6


def test_ik_path_keeps_the_branch_of_its_start():
    """A wrist flipped by 2 pi is the same pose: the path stays with the start's joint values."""
    _, position, orientation = wavy(2.0)
    q_start = kinematics.ik_path(position[:1], orientation[:1], kinematics.HOME)[0]
    flipped = q_start + [0, 0, 0, 0, 0, 2 * np.pi]
    q = kinematics.ik_path(position, orientation, flipped)
    assert abs(q[0, 5] - flipped[5]) < 1e-2 and np.abs(np.diff(q, axis=0)).max() < 0.05


def test_unreachable_sample_is_named():
    t, position, orientation = wavy(3.0)
    position[170:] += [0.8, 0.0, 0.0]        # out of reach from sample 170 on
    with pytest.raises(kinematics.UnsolvedSample, match="no joint solution") as exc:
        kinematics.ik_path(position, orientation, kinematics.HOME)
    assert exc.value.sample == 170


def test_every_sample_is_checked_for_singularities():
    """One sample near the wrist singularity in a long path is found and named."""
    q = np.tile(kinematics.HOME, (400, 1))
    q[:, 4] = np.linspace(1.1, 0.0512, 400)     # joint 5 runs towards 0, no sample on the margin
    poses = [kinematics.fk(qi) for qi in q]
    path = TcpTrajectory(np.arange(400) * 0.01, np.array([p for p, _ in poses]), np.array([o for _, o in poses]))
    first = int(np.argmax(q[:, 4] < Limits().singularity_margin))
    with pytest.raises(TrajectoryRefused, match=f"sample {first} .*wrist singularity"):
        check_trajectory(path, Limits(), kinematics.HOME, at_rest=False)   # at speed at its ends: not the point here
