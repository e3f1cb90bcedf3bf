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


_FIXED = np.stack([_fixed(xyz, roll) for xyz, roll in JOINT_ORIGINS])  # (6, 4, 4)
_EYE6 = np.eye(6)


def _as_joints(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise ValueError(f"joints must be 6 finite numbers (rad), got {q!r}")
    return q


def _frames(q: np.ndarray) -> np.ndarray:
    """World frames (N, 6, 4, 4) of joints 1..6 after their rotation for joint vectors q (N, 6)."""
    c, s = np.cos(q)[:, :, None], np.sin(q)[:, :, None]
    frames = np.empty((len(q), 6, 4, 4))
    parent = np.broadcast_to(np.eye(4), (len(q), 4, 4))
    for i in range(6):
        # parent @ fixed transform as one (4N x 4) product, then the z rotation turns columns x and y
        T = (parent.reshape(-1, 4) @ _FIXED[i]).reshape(-1, 4, 4)
        x, y = T[:, :, 0].copy(), T[:, :, 1]
        T[:, :, 0] = c[:, i] * x + s[:, i] * y
        T[:, :, 1] = c[:, i] * y - s[:, i] * x
        frames[:, i] = parent = T
    return frames


def _tcp(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP positions (N, 3) and rotation matrices (N, 3, 3) from `_frames`."""
    flange = frames[:, 5]
    return flange[:, :3, 3] + TCP_OFFSET * flange[:, :3, 2], flange[:, :3, :3]


def joint_frames(q) -> list[np.ndarray]:
    """World 4x4 frames of joints 1..6 after their rotation (index 5 is the flange)."""
    return list(_frames(_as_joints(q)[None])[0])


def fk_matrix(q) -> np.ndarray:
    """T_base_tcp as a 4x4 array."""
    p, R = _tcp(_frames(_as_joints(q)[None]))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R[0], p[0]
    return T


def flange(q) -> np.ndarray:
    """Flange position (3,) in the base frame."""
    return _frames(_as_joints(q)[None])[0, 5, :3, 3].copy()


def fk(q) -> tuple[np.ndarray, np.ndarray]:
    """TCP position (3,) m and orientation (4,) xyzw in the base frame."""
    T = fk_matrix(q)
    return T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()


def wrist_centre(q) -> np.ndarray:
    """Origin of joint 5 (where the wrist axes 4 and 5 meet)."""
    return _frames(_as_joints(q)[None])[0, 4, :3, 3].copy()


def _jacobian(frames: np.ndarray) -> np.ndarray:
    """Geometric Jacobians (N, 6, 6) of the TCP from `_frames`: rows linear then angular velocity."""
    p, _ = _tcp(frames)
    z = frames[:, :, :3, 2]                       # (N, 6, 3) joint axes
    d = p[:, None] - frames[:, :, :3, 3]          # joint origin to TCP
    J = np.empty((len(frames), 6, 6))
    J[:, 0] = z[..., 1] * d[..., 2] - z[..., 2] * d[..., 1]   # z x d, row by row
    J[:, 1] = z[..., 2] * d[..., 0] - z[..., 0] * d[..., 2]
    J[:, 2] = z[..., 0] * d[..., 1] - z[..., 1] * d[..., 0]
    J[:, 3:] = z.transpose(0, 2, 1)
    return J


def _rotvec(E: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of rotation matrices E (N, 3, 3) (scipy's from_matrix is slow for few)."""
    s = 0.5 * np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1)
    sin = np.linalg.norm(s, axis=1)   # s = sin(angle) * axis
    angle = np.arctan2(sin, 0.5 * (np.trace(E, axis1=1, axis2=2) - 1.0))
    return s * np.where(sin > 1e-12, angle / np.maximum(sin, 1e-12), 1.0)[:, None]


def jacobian(q) -> np.ndarray:
    """Geometric Jacobian (6, 6) of the TCP: rows are linear then angular velocity in the base frame."""
    return _jacobian(_frames(_as_joints(q)[None]))[0]


def joint_problem(q: np.ndarray, margin: float, joint_limits=None) -> tuple[int, str] | None:
    """The first row of joint vectors `q` (N, 6) outside the joint limits (`joint_limits` (6, 2) rad, by
    default the vendor's JOINT_LIMITS) or within `margin` (rad) of a singularity (wrist, elbow, shoulder),
    and what is wrong with it; None if every row is fine."""
    q = np.asarray(q, dtype=float).reshape(-1, 6)
    limits = JOINT_LIMITS if joint_limits is None else np.asarray(joint_limits, dtype=float).reshape(6, 2)
    lo, hi = limits[:, 0] - 1e-9, limits[:, 1] + 1e-9
    wrist = np.abs(np.arctan2(np.sin(q[:, 4]), np.cos(q[:, 4])))
    elbow = np.abs(np.arctan2(np.sin(q[:, 2] - ELBOW_STRAIGHT), np.cos(q[:, 2] - ELBOW_STRAIGHT)))
    radius = np.hypot(*_frames(q)[:, 4, :2, 3].T)
    outside = (q < lo) | (q > hi)
    bad = outside.any(axis=1) | (wrist < margin) | (elbow < margin) | (radius < SHOULDER_MIN_RADIUS)
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    if outside[i].any():
        j = int(np.argmax(outside[i]))
        return i, (f"joint{j + 1} = {np.degrees(q[i, j]):.1f} deg outside "
                   f"[{np.degrees(limits[j, 0]):.1f}, {np.degrees(limits[j, 1]):.1f}] deg")
    if wrist[i] < margin:
        return i, f"wrist singularity: |joint5| = {abs(q[i, 4]):.3f} rad < margin {margin:.3f}"
    if elbow[i] < margin:
        return i, f"elbow singularity: joint3 {q[i, 2]:.3f} rad is {elbow[i]:.3f} rad from the stretched arm"
    return i, f"shoulder singularity: wrist centre {radius[i]:.3f} m from the joint-1 axis"


class UnsolvedSample(TrajectoryRefused):
    """`ik_path` found no joint solution for sample `sample` of the path."""

    def __init__(self, message: str, sample: int):
        super().__init__(message)
        self.sample = sample


def _dls(target_p, target_R, q, tol: float, max_iter: int, damping: float):
    """Damped least squares for N poses at once: targets (N, 3) and (N, 3, 3) from joints q (N, 6).

    Steps are capped at 0.3 rad and joints clipped to their limits. Returns the joints, which rows
    converged (position within `tol` m, rotation within 10 `tol` rad), and the last residuals (N, 2).
    """
    q = q.copy()
    residual = np.full((len(q), 2), np.inf)
    within = np.zeros(len(q), dtype=bool)    # has been within tol: one more step, then done
    active = np.arange(len(q))
    for _ in range(max_iter):
        frames = _frames(q[active])
        p, R = _tcp(frames)
        e_pos = target_p[active] - p
        e_rot = _rotvec(target_R[active] @ R.transpose(0, 2, 1))
        residual[active] = np.stack([np.linalg.norm(e_pos, axis=1), np.linalg.norm(e_rot, axis=1)], axis=1)
        # a row within tol takes one more step before it stops: stopped on the first iterate under tol (or
        # on a warm start already there), a path's joints carry up to 0.1 mm of error that changes from
        # sample to sample, and the set points jump (2 m/s^2, tests/drivers/test_limits_property.py)
        now_within = (residual[active, 0] < tol) & (residual[active, 1] < 10 * tol)
        going = ~(now_within & within[active])
        within[active[now_within]] = True
        active, frames = active[going], frames[going]
        if not len(active):
            break
        e = np.concatenate([e_pos[going], 0.3 * e_rot[going]], axis=1)  # weight rotation error: 0.3 m per rad
        J = _jacobian(frames)
        J[:, 3:] *= 0.3
        JT = np.ascontiguousarray(J.transpose(0, 2, 1))
        dq = (JT @ np.linalg.solve(J @ JT + damping ** 2 * _EYE6, e[..., None]))[..., 0]
        dq *= np.minimum(1.0, 0.3 / np.maximum(np.abs(dq).max(axis=1), 1e-12))[:, None]
        q[active] = np.clip(q[active] + dq, JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1])
    return q, within, residual


def _unsolved(position, R, residual, max_iter: int) -> str:
    return (f"no joint solution for TCP position {np.round(position, 4).tolist()} m, orientation "
            f"{np.round(Rotation.from_matrix(R).as_quat(), 3).tolist()} (xyzw): residual "
            f"{residual[0] * 1000:.1f} mm, {np.degrees(residual[1]):.1f} deg after {max_iter} iterations "
            "(outside reach or joint limits)")


def ik(position, quat, q_init=None, tol: float = 1e-4, max_iter: int = 200, damping: float = 0.02):
    """Joints (6,) placing the TCP at `position` (m) with orientation `quat` (xyzw), nearest `q_init`.

    Damped least squares with steps capped at 0.3 rad and joints clipped to their limits. Raises
    TrajectoryRefused naming the pose and the residual when it does not converge (unreachable pose).
    """
    target_p = np.asarray(position, dtype=float).reshape(1, 3)
    target_R = Rotation.from_quat(np.asarray(quat, dtype=float).reshape(1, 4)).as_matrix()
    q0 = HOME if q_init is None else _as_joints(q_init)
    q, ok, residual = _dls(target_p, target_R, q0[None], tol, max_iter, damping)
    if not ok[0]:
        raise TrajectoryRefused(_unsolved(target_p[0], target_R[0], residual[0], max_iter))
    return q[0]


# ik_path solves a path coarse to fine, each stride's samples all at once: one sample in STRIDES[0] from
# q_start, then at each finer stride those not yet solved from the joint interpolation of those that are.
# That is kept when every sample converged and no two neighbours (q_start first) differ by more than JUMP
# (rad: no change of branch); otherwise the path is solved sample after sample, each from the one before,
# as `ik` would be called.
STRIDES = (40, 4, 1)
JUMP = 0.3


def ik_path(positions, quats, q_start, tol: float = 1e-4, max_iter: int = 200, damping: float = 0.02):
    """Joints (M, 6) for the TCP poses of a path (positions (M, 3) m, quats (M, 4) xyzw), each sample the
    solution nearest the one before it, the first nearest `q_start`: what `ik` sample after sample,
    warm-started, gives, at a fraction of the cost. Raises UnsolvedSample naming the first sample
    without a solution."""
    target_p = np.asarray(positions, dtype=float).reshape(-1, 3)
    target_R = Rotation.from_quat(np.asarray(quats, dtype=float).reshape(-1, 4)).as_matrix()
    solve = lambda idx, q0: _dls(target_p[idx], target_R[idx], q0, tol, max_iter, damping)  # noqa: E731
    q_start = _as_joints(q_start)
    q = _coarse_to_fine(len(target_p), solve, q_start)
    if q is not None:
        return q
    q, q_prev = np.empty((len(target_p), 6)), q_start
    for i in range(len(target_p)):
        q_i, ok, residual = solve([i], q_prev[None])
        if not ok[0]:
            raise UnsolvedSample(_unsolved(target_p[i], target_R[i], residual[0], max_iter), i)
        q[i] = q_prev = q_i[0]
    return q


def _coarse_to_fine(m: int, solve, q_start: np.ndarray) -> np.ndarray | None:
    """ik_path's fast way (see STRIDES), or None where it does not hold."""
    q = np.empty((m, 6))
    solved = np.zeros(m, dtype=bool)
    for stride in STRIDES:
        new = np.unique(np.append(np.arange(0, m, stride), m - 1))
        new = new[~solved[new]]
        if not len(new):
            continue
        known = np.nonzero(solved)[0]
        guess = (np.stack([np.interp(new, known, q[known, j]) for j in range(6)], axis=1) if len(known)
                 else np.broadcast_to(q_start, (len(new), 6)))
        q_new, ok, _ = solve(new, guess)
        if not ok.all():
            return None
        q[new], solved[new] = q_new, True
    return q if np.abs(np.diff(np.vstack([q_start, q]), axis=0)).max() <= JUMP else None
