"""xArm6 forward and inverse kinematics from UFACTORY's URDF joint origins (docs/design.md), no simulator needed.

The chain is hand-written with numpy (six fixed transforms and z rotations) rather than loaded from the MJCF
so that the real-arm driver can check joint limits without MuJoCo; tests check it matches
`drivers/sim/assets/xarm6.xml`. IK is damped least squares on the geometric Jacobian, warm-started from
`q_init`, respecting the vendor's joint limits.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .robot import TrajectoryRefused

# (xyz, roll about x) of each joint origin in its parent link; every joint axis is the local z.
JOINT_ORIGINS = (
    ((0.0, 0.0, 0.267), 0.0),
    ((0.0, 0.0, 0.0), -np.pi / 2),
    ((0.0535, -0.2845, 0.0), 0.0),
    ((0.0775, 0.3425, 0.0), -np.pi / 2),
    ((0.0, 0.0, 0.0), np.pi / 2),
    ((0.076, 0.097, 0.0), -np.pi / 2),
)
JOINT_LIMITS = np.radians([[-360, 360], [-118, 120], [-225, 11], [-360, 360], [-97, 180], [-360, 360]])
TCP_OFFSET = 0.172  # m along the flange z axis (the xArm gripper)
# Joint 3 angle at which the upper arm and forearm line up (arm stretched): the elbow singularity.
ELBOW_STRAIGHT = float(np.arctan2(-0.2845, 0.0535) - np.arctan2(0.3425, 0.0775))
# Wrist centre closer than this to the joint-1 axis is the shoulder singularity (m).
SHOULDER_MIN_RADIUS = 0.05
# A convenient rest configuration: TCP about (0.35, 0, 0.30) pointing down, far from singularities.
HOME = np.array([0.0, -0.35, -0.75, 0.0, 1.10, 0.0])


def _fixed(xyz, roll) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", roll).as_matrix()
    T[:3, 3] = xyz
    return T


_FIXED = [_fixed(xyz, roll) for xyz, roll in JOINT_ORIGINS]


def _as_joints(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise ValueError(f"joints must be 6 finite numbers (rad), got {q!r}")
    return q


def joint_frames(q) -> list[np.ndarray]:
    """World 4x4 frames of joints 1..6 after their rotation (index 5 is the flange)."""
    q = _as_joints(q)
    T = np.eye(4)
    frames = []
    for Tf, qi in zip(_FIXED, q, strict=True):
        c, s = np.cos(qi), np.sin(qi)
        Rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        T = T @ Tf @ Rz
        frames.append(T)
    return frames


def fk_matrix(q) -> np.ndarray:
    """T_base_tcp as a 4x4 array."""
    T = joint_frames(q)[-1].copy()
    T[:3, 3] += TCP_OFFSET * T[:3, 2]
    return T


def flange(q) -> np.ndarray:
    """Flange position (3,) in the base frame."""
    return joint_frames(q)[-1][:3, 3].copy()


def fk(q) -> tuple[np.ndarray, np.ndarray]:
    """TCP position (3,) m and orientation (4,) xyzw in the base frame."""
    T = fk_matrix(q)
    return T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()


def wrist_centre(q) -> np.ndarray:
    """Origin of joint 5 (where the wrist axes 4 and 5 meet)."""
    return joint_frames(q)[4][:3, 3].copy()


def jacobian(q) -> np.ndarray:
    """Geometric Jacobian (6, 6) of the TCP: rows are linear then angular velocity in the base frame."""
    frames = joint_frames(q)
    p = frames[-1][:3, 3] + TCP_OFFSET * frames[-1][:3, 2]
    J = np.empty((6, 6))
    for i, T in enumerate(frames):
        z = T[:3, 2]
        J[:3, i] = np.cross(z, p - T[:3, 3])
        J[3:, i] = z
    return J


def singularity_problem(q, margin: float) -> str | None:
    """Which singularity `q` is within `margin` (rad) of (wrist, elbow, shoulder), or None."""
    q = _as_joints(q)
    if abs(np.arctan2(np.sin(q[4]), np.cos(q[4]))) < margin:
        return f"wrist singularity: |joint5| = {abs(q[4]):.3f} rad < margin {margin:.3f}"
    elbow = np.arctan2(np.sin(q[2] - ELBOW_STRAIGHT), np.cos(q[2] - ELBOW_STRAIGHT))
    if abs(elbow) < margin:
        return f"elbow singularity: joint3 {q[2]:.3f} rad is {abs(elbow):.3f} rad from the stretched arm"
    radius = float(np.hypot(*wrist_centre(q)[:2]))
    if radius < SHOULDER_MIN_RADIUS:
        return f"shoulder singularity: wrist centre {radius:.3f} m from the joint-1 axis"
    return None


def joint_limit_problem(q) -> str | None:
    """Which joint is outside the vendor's limits, or None."""
    q = _as_joints(q)
    for i, (lo, hi) in enumerate(JOINT_LIMITS):
        if not lo - 1e-9 <= q[i] <= hi + 1e-9:
            return (f"joint{i + 1} = {np.degrees(q[i]):.1f} deg outside "
                    f"[{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg")
    return None


def ik(position, quat, q_init=None, tol: float = 1e-4, max_iter: int = 200, damping: float = 0.02):
    """Joints (6,) placing the TCP at `position` (m) with orientation `quat` (xyzw), nearest `q_init`.

    Damped least squares with steps capped at 0.3 rad and joints clipped to their limits. Raises
    TrajectoryRefused naming the pose and the residual when it does not converge (unreachable pose).
    """
    target_p = np.asarray(position, dtype=float).reshape(3)
    target_R = Rotation.from_quat(np.asarray(quat, dtype=float).reshape(4))
    q = HOME.copy() if q_init is None else _as_joints(q_init).copy()
    lam2 = damping ** 2
    for _ in range(max_iter):
        T = fk_matrix(q)
        e_pos = target_p - T[:3, 3]
        e_rot = (target_R * Rotation.from_matrix(T[:3, :3]).inv()).as_rotvec()
        if np.linalg.norm(e_pos) < tol and np.linalg.norm(e_rot) < 10 * tol:
            return q
        e = np.concatenate([e_pos, 0.3 * e_rot])  # weight rotation error: 0.3 m per rad
        J = jacobian(q)
        J[3:] *= 0.3
        dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
        step = np.max(np.abs(dq))
        if step > 0.3:
            dq *= 0.3 / step
        q = np.clip(q + dq, JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1])
    raise TrajectoryRefused(
        f"no joint solution for TCP position {np.round(target_p, 4).tolist()} m, orientation "
        f"{np.round(target_R.as_quat(), 3).tolist()} (xyzw): residual {np.linalg.norm(e_pos) * 1000:.1f} mm, "
        f"{np.degrees(np.linalg.norm(e_rot)):.1f} deg after {max_iter} iterations (outside reach or joint limits)")
