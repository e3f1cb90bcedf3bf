"""Preprocessing of demos: resampling (linear, Slerp for quaternions), phase, idle trimming, alignment."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import interp1d
from scipy.spatial.transform import Rotation, Slerp

from .demos import Demo
from .rotations import continuous_quaternions

QUAT = slice(3, 7)


def phase(t: np.ndarray) -> np.ndarray:
    """Times mapped linearly onto [0, 1]."""
    t = np.asarray(t, dtype=float)
    return (t - t[0]) / (t[-1] - t[0])


def interpolate(demo: Demo, t_new: np.ndarray) -> np.ndarray:
    """Samples of `demo` at times `t_new` (inside its time span): linear, Slerp for a pose's quaternion."""
    y = interp1d(demo.t, demo.y, axis=0, assume_sorted=True)(t_new)
    if demo.pose:
        slerp = Slerp(demo.t, Rotation.from_quat(demo.y[:, QUAT]))
        y[:, QUAT] = continuous_quaternions(slerp(t_new).as_quat())
        if np.dot(y[0, QUAT], demo.y[0, QUAT]) < 0:
            y[:, QUAT] *= -1
    return y


def resample(demo: Demo, dt: float) -> Demo:
    """The demo on a uniform grid from its first to its last time, step as close to `dt` as fits."""
    n = max(int(round(demo.duration / dt)), 4) + 1
    t_new = np.linspace(demo.t[0], demo.t[-1], n)
    return Demo(t=t_new, y=interpolate(demo, t_new), pose=demo.pose, source=demo.source, sha256=demo.sha256)


def resample_phase(demo: Demo, n: int) -> np.ndarray:
    """`n` samples of the demo at equally spaced phases in [0, 1] (its own duration normalised)."""
    return interpolate(demo, np.linspace(demo.t[0], demo.t[-1], n))


def align(demos: list[Demo], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Demos of different durations on one phase grid: (phases (n,), samples (n_demos, n, D)).

    Alignment is linear time normalisation: every demo's start maps to phase 0 and its end to phase 1.
    """
    return np.linspace(0.0, 1.0, n), np.stack([resample_phase(d, n) for d in demos])


def trim_idle(demo: Demo, tolerance: float = 0.002, min_idle: float = 0.5) -> Demo:
    """Drop idle runs at the start and the end, keeping one rest sample on each side.

    A leading (trailing) run is idle while every channel stays within `tolerance` times that channel's
    range of its first (last) value, and only when it lasts at least `min_idle` s: a shorter one is the
    slow start or end of the motion itself (a minimum-jerk motion of T s stays within 0.2 % of its range
    for its first and last 0.058 T), which trimming would cut. Constant channels are ignored. The gripper
    counts as a channel, so a grasp at rest is kept.
    """
    y = demo.y
    span = np.ptp(y, axis=0)
    moving = span > 1e-12
    if not moving.any():
        return demo
    scaled = y[:, moving] / span[moving]
    away_from_start = np.flatnonzero((np.abs(scaled - scaled[0]) > tolerance).any(axis=1))
    away_from_end = np.flatnonzero((np.abs(scaled - scaled[-1]) > tolerance).any(axis=1))
    first = max(away_from_start[0] - 1, 0)
    last = min(away_from_end[-1] + 1, len(y) - 1)
    if demo.t[first] - demo.t[0] < min_idle:
        first = 0
    if demo.t[-1] - demo.t[last] < min_idle:
        last = len(y) - 1
    if last - first + 1 < 5 or (first, last) == (0, len(y) - 1):
        return demo
    keep = slice(first, last + 1)
    return Demo(t=demo.t[keep], y=y[keep], pose=demo.pose, source=demo.source, sha256=demo.sha256)
