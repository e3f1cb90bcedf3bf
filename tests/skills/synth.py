"""Synthetic demonstrations for the skills tests: minimum-jerk reaches with a gripper close, a shake, curved
2-D shapes (LASA-like among them)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skills import Demo

POSE_HEADER = "t,x,y,z,qx,qy,qz,qw,gripper"


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 10 tau^3 - 15 tau^4 + 6 tau^5 on tau in [0, 1]."""
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def reach(start, goal, duration=2.0, rate=100.0, rot_start=(0, 0, 0), rot_goal=(0, 0, 0.6), lift=0.05,
          close_at=0.8, rest=0.0, noise=0.0, seed=0) -> Demo:
    """A pose demo: minimum-jerk reach with a lift bump in z, an orientation change from rotation vector
    `rot_start` to `rot_goal`, the gripper closing from 850 to 200 around phase `close_at`, `rest` s idle."""
    n = int(round(duration * rate)) + 1
    t = np.linspace(0.0, duration, n)
    s = min_jerk(t / duration)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    pos = start + s[:, None] * (goal - start)
    pos[:, 2] += lift * np.sin(np.pi * s)
    r0, r1 = Rotation.from_rotvec(rot_start), Rotation.from_rotvec(rot_goal)
    rel = (r0.inv() * r1).as_rotvec()
    rots = r0 * Rotation.from_rotvec(s[:, None] * rel)
    gripper = 850 - 650 / (1 + np.exp(-(t / duration - close_at) * 40))
    y = np.column_stack([pos, rots.as_quat(), gripper])
    if noise:
        y[:, :3] += np.random.default_rng(seed).normal(0, noise, (n, 3))
    if rest:
        k = int(rest * rate)
        y = np.vstack([np.repeat(y[:1], k, 0), y, np.repeat(y[-1:], k, 0)])
        t = np.arange(len(y)) / rate
    return Demo.from_arrays(t, y, pose=True, source=f"<reach {seed}>")


def reaches(n=4, duration=2.0, seed=0, **kw) -> list[Demo]:
    """`n` reaches from varied starts to varied goals, varied durations."""
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n):
        start = np.array([0.30, -0.20, 0.20]) + rng.uniform(-0.03, 0.03, 3)
        goal = np.array([0.45, 0.15, 0.10]) + rng.uniform(-0.03, 0.03, 3)
        demos.append(reach(start, goal, duration=duration * rng.uniform(0.9, 1.1),
                           rot_goal=(0, 0, 0.6 + rng.uniform(-0.1, 0.1)), seed=i, **kw))
    return demos


def shake(duration=4.0, rate=100.0, freq=2.0, amp=0.04, centre=(0.4, 0.0, 0.3), seed=0) -> Demo:
    """A pose demo: oscillation along y (and a little z at twice the frequency) with smooth ramps."""
    t = np.arange(int(duration * rate) + 1) / rate
    ramp = min_jerk(np.clip(t / 0.5, 0, 1)) * min_jerk(np.clip((duration - t) / 0.5, 0, 1))
    pos = np.tile(np.asarray(centre, float), (len(t), 1))
    pos[:, 1] += ramp * amp * np.sin(2 * np.pi * freq * t)
    pos[:, 2] += ramp * 0.3 * amp * np.sin(4 * np.pi * freq * t + 0.5)
    rots = Rotation.from_rotvec(np.column_stack([ramp * 0.2 * np.sin(2 * np.pi * freq * t), 0 * t, 0 * t]))
    y = np.column_stack([pos, rots.as_quat(), np.full(len(t), 200.0)])
    return Demo.from_arrays(t, y, pose=True, source=f"<shake {seed}>")


def write_csv(path, demo: Demo) -> None:
    """Write a pose demo as the recorder's CSV."""
    rows = np.column_stack([demo.t, demo.y])
    np.savetxt(path, rows, delimiter=",", header=POSE_HEADER, comments="", fmt="%.9g")


def write_demos(folder, demos: list[Demo], prefix: str = "d") -> None:
    """The demos as the recorder's CSVs `<prefix><i>.csv` in `folder` (made here)."""
    folder.mkdir(parents=True)
    for i, demo in enumerate(demos):
        write_csv(folder / f"{prefix}{i}.csv", demo)


def _jittered_spline(points: np.ndarray, rng):
    """A spline through `points` moved by ~2 mm (less towards the last, the goal)."""
    from scipy.interpolate import CubicSpline

    moved = points + rng.normal(0, 2.0, points.shape) * np.linspace(1, 0, len(points))[:, None]
    return CubicSpline(np.linspace(0, 1, len(points)), moved)


SHAPES = {  # control points of curved 2-D shapes (mm, ending at the origin like handwriting benchmarks)
    "arc": [(-40, 0), (-30, 25), (-5, 35), (15, 20), (0, 0)],
    "s": [(-35, 30), (-5, 35), (-20, 10), (5, -5), (-10, -20), (0, 0)],
    "hook": [(30, 40), (-10, 30), (-25, 5), (-5, -15), (0, 0)],
    "loop": [(-30, -20), (0, 20), (15, 5), (-5, -5), (10, 15), (0, 0)],
}


def curved_shape(name: str, demos: int = 4, samples: int = 1000, noise: float = 0.02, seed: int = 0) -> list[Demo]:
    """Noisy 2-D demos of one shape in SHAPES (a spline through its control points, each demo's points
    moved by ~2 mm, measurement noise `noise` mm): every other demo starts moving at its first sample; the others start from rest, a short idle before and after."""
    rng = np.random.default_rng(seed)
    points = np.asarray(SHAPES[name], float)
    out = []
    for i in range(demos):
        spline = _jittered_spline(points, rng)
        duration = rng.uniform(3.0, 4.0)
        tau = np.linspace(0, 1, samples)
        if i % 2 == 0:  # moving at once (a minimum-jerk profile entered at 3 % of its course)
            s = (min_jerk(0.03 + 0.97 * tau) - min_jerk(0.03)) / (1 - min_jerk(0.03))
        else:  # from rest: 10 % idle before and after a minimum-jerk motion
            s = min_jerk(np.clip((tau - 0.1) / 0.8, 0, 1))
        y = spline(s) + rng.normal(0, noise, (samples, 2))
        out.append(Demo.from_arrays(tau * duration, y, source=f"<{name} {i}>"))
    return out


def lasa_like(name: str, demos: int = 7, samples: int = 1000, noise: float = 0.01, seed: int = 0) -> list[Demo]:
    """Demos shaped like the LASA handwriting dataset's (7 per shape, 1000 samples, mm, ending at the
    origin) for one shape of SHAPES: a spline through its control points, each demo's points moved by
    ~2 mm, traversed from rest to rest with slow ends (a regularised incomplete beta profile, velocity
    rising as t^1.5 to t^2.5), 3 to 5 s, measurement noise `noise` mm. No idle samples: every sample is
    part of the motion."""
    from scipy.special import betainc

    rng = np.random.default_rng(seed)
    points = np.asarray(SHAPES[name], float)
    out = []
    for i in range(demos):
        spline = _jittered_spline(points, rng)
        tau = np.linspace(0, 1, samples)
        y = spline(betainc(*rng.uniform(2.5, 3.5, 2), tau)) + rng.normal(0, noise, (samples, 2))
        out.append(Demo.from_arrays(tau * rng.uniform(3.0, 5.0), y, source=f"<{name}-like {i}>"))
    return out
