"""The SDK's units against the project's: millimetres and roll, pitch, yaw degrees (the SDK's fixed-axis
x-y-z convention, scipy's lower-case "xyz") for metres and xyzw quaternions."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def rpy_degrees(quat_xyzw: np.ndarray) -> np.ndarray:
    """xyzw quaternions (..., 4) to the SDK's roll, pitch, yaw in degrees (..., 3)."""
    return Rotation.from_quat(quat_xyzw).as_euler("xyz", degrees=True)


def quat_from_rpy_degrees(rpy_deg) -> np.ndarray:
    """The SDK's roll, pitch, yaw in degrees (..., 3) to xyzw quaternions (..., 4)."""
    return Rotation.from_euler("xyz", rpy_deg, degrees=True).as_quat()


def to_sdk_poses(position: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """TCP poses (N, 3) m and (N, 4) xyzw to the SDK's (N, 6) x, y, z mm and roll, pitch, yaw degrees."""
    return np.hstack([1000.0 * np.atleast_2d(position), np.atleast_2d(rpy_degrees(orientation))])


def from_sdk_pose(pose, is_radian: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The SDK's [x, y, z, roll, pitch, yaw] (mm, degrees unless `is_radian`) to (m, xyzw)."""
    rpy = np.asarray(pose[3:6], dtype=float)
    return np.asarray(pose[:3], dtype=float) / 1000.0, quat_from_rpy_degrees(np.degrees(rpy) if is_radian else rpy)
