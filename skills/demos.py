"""Demonstrations: `Demo` (a timed D-dimensional trajectory) and the CSV loader with `FILE:LINE:` errors."""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import DemoError
from .rotations import continuous_quaternions

POSE_COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
MIN_ROWS = 5
QUAT_NORM_TOL = 0.05  # larger deviations from a unit norm are errors, smaller ones are normalised


@dataclass(frozen=True)
class Demo:
    """One demonstration: times `t` (N,) strictly increasing and samples `y` (N, D).

    Pose demos (`pose=True`) have D = 8: position x y z (m), quaternion qx qy qz qw, gripper (0..850);
    their quaternions are unit and in one hemisphere (each one's dot product with the previous >= 0).
    """

    t: np.ndarray
    y: np.ndarray
    pose: bool = False
    source: str = "<array>"
    sha256: str = field(default="", compare=False)

    @classmethod
    def from_arrays(cls, t, y, pose: bool = False, source: str = "<array>") -> Demo:
        """Build and check a demo from arrays; a pose demo may omit the gripper column (then 0)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            y = y[:, None]
        if y.ndim != 2 or len(y) != len(t):
            raise DemoError(f"{source}: t has {len(t)} samples but y has shape {y.shape}")
        if pose and y.shape[1] == 7:
            y = np.column_stack([y, np.zeros(len(y))])
        if pose and y.shape[1] != 8:
            raise DemoError(f"{source}: a pose demo needs 7 or 8 columns (x y z qx qy qz qw [gripper]), "
                            f"got {y.shape[1]}")
        if len(t) < MIN_ROWS:
            raise DemoError(f"{source}: {len(t)} samples, at least {MIN_ROWS} needed")
        bad = np.flatnonzero(~np.isfinite(y).all(axis=1) | ~np.isfinite(t))
        if bad.size:
            raise DemoError(f"{source}: sample {bad[0]}: NaN or infinite value")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            i = back[0] + 1
            raise DemoError(f"{source}: sample {i}: time {t[i]} does not increase (previous {t[i - 1]})")
        if pose:
            y = y.copy()
            y[:, 3:7] = _unit_quaternions(y[:, 3:7], source)
        digest = hashlib.sha256(np.ascontiguousarray(np.column_stack([t, y])).tobytes()).hexdigest()
        return cls(t=t, y=y, pose=pose, source=source, sha256=digest)

    @property
    def dim(self) -> int:
        return self.y.shape[1]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def _unit_quaternions(q: np.ndarray, source: str) -> np.ndarray:
    """Normalise near-unit quaternions and put them in one hemisphere; far-from-unit ones are errors."""
    norms = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUAT_NORM_TOL)
    if bad.size:
        raise DemoError(f"{source}: sample {bad[0]}: quaternion norm {norms[bad[0]]:.3f} is far from 1")
    return continuous_quaternions(q / norms[:, None])


def read_csv(path: str | Path) -> Demo:
    """Read one pose CSV (header `t,x,y,z,qx,qy,qz,qw,gripper`, any column order, extra columns ignored)."""
    path = Path(path)
    name = str(path)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8-sig")
    except OSError as exc:
        raise DemoError(f"{name}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise DemoError(f"{name}:1: not a text CSV file") from None
    rows = csv.reader(text.splitlines())
    header = next(rows, None)
    if not header:
        raise DemoError(f"{name}:1: empty file, expected the header {','.join(POSE_COLUMNS)}")
    header = [h.strip() for h in header]
    missing = [c for c in POSE_COLUMNS if c not in header]
    if missing:
        raise DemoError(f"{name}:1: missing column(s) {', '.join(missing)} "
                        f"(expected {','.join(POSE_COLUMNS)})")
    twice = [c for c in POSE_COLUMNS if header.count(c) > 1]
    if twice:
        raise DemoError(f"{name}:1: column(s) {', '.join(twice)} appear more than once: which one is meant?")
    index = [header.index(c) for c in POSE_COLUMNS]
    values = []
    lines = []
    for lineno, row in enumerate(rows, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise DemoError(f"{name}:{lineno}: {len(row)} fields, the header has {len(header)}")
        sample = []
        for col, i in zip(POSE_COLUMNS, index, strict=True):
            try:
                v = float(row[i])
            except ValueError:
                raise DemoError(f"{name}:{lineno}: column {col}: {row[i].strip()!r} is not a number") from None
            if not math.isfinite(v):
                raise DemoError(f"{name}:{lineno}: column {col}: {row[i].strip()} is not a finite number")
            sample.append(v)
        if values and sample[0] <= values[-1][0]:
            raise DemoError(f"{name}:{lineno}: time {sample[0]} does not increase (previous {values[-1][0]})")
        values.append(sample)
        lines.append(lineno)
    if len(values) < MIN_ROWS:
        raise DemoError(f"{name}:{lines[-1] if lines else 1}: {len(values)} data rows, at least {MIN_ROWS} needed")
    data = np.array(values)
    norms = np.linalg.norm(data[:, 4:8], axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUAT_NORM_TOL)
    if bad.size:
        raise DemoError(f"{name}:{lines[bad[0]]}: quaternion norm {norms[bad[0]]:.3f} is far from 1")
    demo = Demo.from_arrays(data[:, 0], data[:, 1:], pose=True, source=name)
    return Demo(t=demo.t, y=demo.y, pose=True, source=name, sha256=hashlib.sha256(raw).hexdigest())


def load_demos(path: str | Path) -> list[Demo]:
    """Load one CSV file or every `*.csv` in a folder (sorted by name)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.csv"))
        if not files:
            raise DemoError(f"{path}: no *.csv demonstration files in this folder")
        return [read_csv(f) for f in files]
    if not path.exists():
        raise DemoError(f"{path}: no such file or folder")
    return [read_csv(path)]
