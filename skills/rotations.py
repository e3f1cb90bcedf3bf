"""Orientation helpers on top of scipy's Rotation: hemisphere continuity, log/exp maps, pose parsing."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import SkillError


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip signs so that each xyzw quaternion's dot product with the previous one is >= 0."""
    q = np.asarray(q, dtype=float)
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    signs = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * signs[:, None]


def log_map(rotations: Rotation, reference: Rotation) -> np.ndarray:
    """Rotation vectors (M, 3) of `reference^-1 * rotations`: the orientation seen from the reference."""
    return (reference.inv() * rotations).as_rotvec()


def exp_map(rotvecs: np.ndarray, reference: Rotation) -> Rotation:
    """Inverse of `log_map`: `reference * exp(rotvecs)`."""
    return reference * Rotation.from_rotvec(np.atleast_2d(rotvecs))


def parse_pose(value, what: str) -> tuple[np.ndarray, Rotation]:
    """A pose given as (position (3,), quaternion xyzw (4,)), a 7-vector, or a dict with
    `position` and `orientation` keys; returns (position, Rotation). Raises SkillError naming `what`."""
    try:
        if isinstance(value, dict):
            position, quat = value["position"], value["orientation"]
        elif isinstance(value, (tuple, list)) and len(value) == 2:
            position, quat = value
        else:
            flat = np.asarray(value, dtype=float).reshape(-1)
            if flat.size not in (7, 8):
                raise ValueError(f"{flat.size} numbers")
            position, quat = flat[:3], flat[3:7]
        position = np.asarray(position, dtype=float).reshape(-1)
        quat = np.asarray(quat, dtype=float).reshape(-1)
    except (KeyError, TypeError, ValueError) as exc:
        raise SkillError(f"{what}: expected a pose (position (3,), quaternion xyzw (4,)) or a 7-vector, "
                         f"got {value!r} ({exc})") from None
    if position.shape != (3,) or quat.shape != (4,):
        raise SkillError(f"{what}: position needs 3 numbers and quaternion 4, got {position.size} and {quat.size}")
    norm = np.linalg.norm(quat)
    if not (np.isfinite(position).all() and np.isfinite(quat).all()) or norm < 1e-9:
        raise SkillError(f"{what}: pose has a non-finite value or a zero quaternion: {value!r}")
    return position, Rotation.from_quat(quat / norm)


def parse_vector(value, dim: int, what: str) -> np.ndarray:
    """A D-vector for generic (non-pose) skills."""
    try:
        vec = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SkillError(f"{what}: expected {dim} numbers, got {value!r}") from None
    if vec.shape != (dim,) or not np.isfinite(vec).all():
        raise SkillError(f"{what}: expected {dim} finite numbers, got {value!r}")
    return vec
