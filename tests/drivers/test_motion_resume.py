"""After an interruption (`run --on-interrupt ask`) a MotionLeaf's learned trajectory goes on from where the
arm is: `drivers.motion.rest_of`."""

import numpy as np
from scipy.spatial.transform import Rotation

from drivers.execution import TcpTrajectory
from drivers.motion import rest_of

T = np.linspace(0.0, 2.0, 201)
OUT_AND_BACK = 0.1 * np.sin(np.pi * T / 2.0)   # 10 cm out along x and back: it passes its points twice
DOWN = Rotation.from_euler("x", np.pi).as_quat()


def _path(gripper=None) -> TcpTrajectory:
    return TcpTrajectory(T.copy(), np.stack([0.4 + OUT_AND_BACK, np.zeros_like(T), 0.3 + 0 * T], axis=1),
                         np.tile(DOWN, (len(T), 1)), gripper)


def test_the_rest_starts_at_the_sample_nearest_the_arm_and_keeps_the_gripper_column():
    gripper = np.linspace(850.0, 100.0, len(T))
    here = [0.4 + OUT_AND_BACK[60] + 0.001, 0.0, 0.3]          # stopped near sample 60, on the way out
    rest = rest_of(_path(gripper), here, progress=60 / 200)
    k = len(T) - len(rest.t)
    assert abs(k - 60) <= 1                                   # 1 mm off the path: the sample at most one away
    assert np.allclose(rest.position, _path().position[k:]) and np.allclose(rest.t, T[k:] - T[k])
    assert np.allclose(rest.gripper, gripper[k:])


def test_a_path_that_passes_a_point_twice_goes_on_from_the_later_pass():
    here = [0.4 + OUT_AND_BACK[170], 0.0, 0.3]                 # the same point as sample 30, on the way back
    assert np.isclose(OUT_AND_BACK[30], OUT_AND_BACK[170])
    rest = rest_of(_path(), here, progress=170 / 200)
    assert len(rest.t) == len(T) - 170


def test_at_the_very_end_two_samples_are_left():
    rest = rest_of(_path(), [0.4, 0.0, 0.3], progress=1.0)
    assert len(rest.t) == 2
