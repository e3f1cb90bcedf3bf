"""Rigid transforms as 4x4 arrays (`T_<to>_<from>`) and the camera-frame conventions."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# OpenCV's camera frame (x right, y down, z forward) is MuJoCo's (x right, y up, z backward) turned
# half a turn about x.
R_MJCAM_CVCAM = np.diag([1.0, -1.0, -1.0])


def make_T(position, rotation=None) -> np.ndarray:
    """4x4 transform from a position (3,) and a rotation (scipy Rotation, 3x3 matrix or xyzw quaternion)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(position, dtype=float).reshape(3)
    if rotation is not None:
        if isinstance(rotation, Rotation):
            T[:3, :3] = rotation.as_matrix()
        else:
            rotation = np.asarray(rotation, dtype=float)
            T[:3, :3] = rotation if rotation.shape == (3, 3) else Rotation.from_quat(rotation).as_matrix()
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (transpose the rotation rather than a general inverse)."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def chain(*transforms: np.ndarray) -> np.ndarray:
    """Compose transforms left to right: chain(T_base_ee, T_ee_cam, T_cam_tag) is T_base_tag."""
    out = np.eye(4)
    for T in transforms:
        out = out @ T
    return out


def pose_of(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), quaternion xyzw (4,)) of a transform."""
    return T[:3, 3].copy(), Rotation.from_matrix(T[:3, :3]).as_quat()
