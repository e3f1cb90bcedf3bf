"""The thesis' Table 5.1 metrics (Section 4.3: Eq. 4.7 to 4.9 and 4.11), comparing a generated trajectory
with a reference demonstration.

Both are compared on a common phase grid (each resampled at `n` equally spaced phases of its own
duration), so trajectories of different durations (BC's rollout) are compared by shape. For pose
trajectories "pos" uses the position and "ori" the orientation; for generic ones "pos" uses all the
dimensions and "ori" is NaN.

Smoothness has two columns, because the thesis is not consistent about it: Eq. 4.11 as printed is
J = integral of |x''(t)|^2 dt, the acceleration's (`J_acc`, m^2/s^3 for metres), while its text calls J
"the derivative of the acceleration" and Table 5.1 gives J in m/s^3. `J_jerk` is the squared-jerk cost,
the integral of |x'''(t)|^2 dt (m^2/s^5). Both are of the generated position, on its own time base.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import trapezoid
from scipy.spatial.distance import directed_hausdorff
from scipy.spatial.transform import Rotation

from .demos import Demo
from .preprocess import resample_phase
from .trajectory import Trajectory

COLUMNS = ("RMSE_pos", "RMSE_ori", "EE_pos", "EE_ori", "d_H", "J_acc", "J_jerk", "t_train")
UNITS = {"RMSE_pos": "m", "RMSE_ori": "deg", "EE_pos": "m", "EE_ori": "deg", "d_H": "m", "J_acc": "m^2/s^3",
         "J_jerk": "m^2/s^5", "t_train": "s"}   # for positions in metres
RHYTHMIC_COLUMNS = ("f", "f_err", "A", "A_err", "t_train")   # Hz, Hz, m, m, s


def _as_demo(x) -> Demo:
    return x.as_demo() if isinstance(x, Trajectory) else x


def _split(y: np.ndarray, pose: bool):
    return (y[:, :3], Rotation.from_quat(y[:, 3:7])) if pose else (y, None)


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean square of the Euclidean distances between matching rows."""
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def angle_deg(a: Rotation, b: Rotation) -> np.ndarray:
    """Angles (deg) of the rotations between matching orientations."""
    return np.degrees((a.inv() * b).magnitude())


def hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance between two point sets (rows)."""
    return float(max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0]))


def squared_derivative_integral(t: np.ndarray, x: np.ndarray, order: int) -> float:
    """Integral over time of the squared norm of the `order`-th time derivative of x (N, D) sampled at
    t (N,) (second-order finite differences, trapezoidal rule)."""
    d = x
    for _ in range(order):
        d = np.gradient(d, t, axis=0, edge_order=2)
    return float(trapezoid(np.sum(d**2, axis=1), t))


def acceleration_cost(t: np.ndarray, x: np.ndarray) -> float:
    """The thesis' Eq. 4.11 as printed: the integral of the squared norm of the second derivative of
    x (N, D) (m^2/s^3 for metres); column `J_acc`."""
    return squared_derivative_integral(t, x, 2)


def jerk(t: np.ndarray, x: np.ndarray) -> float:
    """The squared-jerk cost: the integral of the squared norm of the third derivative of x (N, D)
    (m^2/s^5 for metres); column `J_jerk`."""
    return squared_derivative_integral(t, x, 3)


def compare(generated, reference, n: int = 200, training_time: float = float("nan")) -> dict[str, float]:
    """Table 5.1 row (`COLUMNS`, in `UNITS`) for one generated trajectory against one reference demo
    (Trajectory or Demo)."""
    gen, ref = _as_demo(generated), _as_demo(reference)
    pose = gen.pose and ref.pose
    gen_pos, gen_rot = _split(resample_phase(gen, n), pose)
    ref_pos, ref_rot = _split(resample_phase(ref, n), pose)
    raw_pos, _ = _split(gen.y, pose)
    row = {"RMSE_pos": rmse(gen_pos, ref_pos), "EE_pos": float(np.linalg.norm(gen_pos[-1] - ref_pos[-1])),
           "d_H": hausdorff(gen_pos, ref_pos), "J_acc": acceleration_cost(gen.t, raw_pos),
           "J_jerk": jerk(gen.t, raw_pos), "t_train": training_time}
    if pose:
        angles = angle_deg(gen_rot, ref_rot)
        row["RMSE_ori"] = float(np.sqrt(np.mean(angles**2)))
        row["EE_ori"] = float(angles[-1])
    else:
        row["RMSE_ori"] = row["EE_ori"] = float("nan")
    return {k: row[k] for k in COLUMNS}


def compare_rhythmic(generated, reference, training_time: float = float("nan")) -> dict[str, float]:
    """Row for a rhythmic skill: the generated oscillation's frequency `f` (Hz) and amplitude `A` (m, the
    position's) and their absolute errors against the reference's (`rhythmic.measure_oscillation`)."""
    from .rhythmic import measure_oscillation

    gen, ref = _as_demo(generated), _as_demo(reference)
    (f, a), (f_ref, a_ref) = (measure_oscillation(d.t, _split(d.y, d.pose)[0]) for d in (gen, ref))
    return {"f": f, "f_err": abs(f - f_ref), "A": a, "A_err": abs(a - a_ref), "t_train": training_time}


def mean_rows(rows: list[dict[str, float]]) -> dict[str, float]:
    """Column-wise mean of several rows (one per demo)."""
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
