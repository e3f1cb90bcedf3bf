"""Demonstrations: `Demo` (a timed D-dimensional trajectory) and the CSV loader with `FILE:LINE:` errors."""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bt_runtime.util.fileio import read_bytes

from .errors import DemoError
from .rotations import continuous_quaternions

POSE_COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
MIN_ROWS = 5
QUAT_NORM_TOL = 0.05  # larger deviations from a unit norm are errors, smaller ones are normalised
# A pose demo's TCP positions are in the base frame, whose origin is the arm's base: the arm reaches about
# 0.7 m, and a person's hand may start a little beyond, so a position further than this is a unit mistake
# (millimetres) or garbage, which would train a model that no motion check lets through
MAX_REACH_M = 1.5
GRIPPER_RANGE = (0.0, 850.0)  # the vendor's units: closed .. open
# One CSV file; parsing costs about 5 times its size. The shipped demos are under 60 KB; this is 100 Hz
# for over 50 minutes
MAX_CSV_BYTES = 32 << 20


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
    def from_arrays(cls, t, y, pose: bool = False, source: str = "<array>", lines: list[int] | None = None) -> Demo:
        """Build and check a demo from arrays; a pose demo may omit the gripper column (then 0). A problem
        names the sample, or with `lines` (each sample's line in `source`) its FILE:LINE."""
        def at(i: int) -> str:
            return f"{source}:{lines[i]}" if lines else f"{source}: sample {i}"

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
            raise DemoError(f"{at(bad[0])}: NaN or infinite value")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            i = back[0] + 1
            raise DemoError(f"{at(i)}: time {t[i]} does not increase (previous {t[i - 1]})")
        if pose:
            _check_plausible(y, at)
            y = y.copy()
            y[:, 3:7] = _unit_quaternions(y[:, 3:7], at)
        digest = hashlib.sha256(np.ascontiguousarray(np.column_stack([t, y])).tobytes()).hexdigest()
        return cls(t=t, y=y, pose=pose, source=source, sha256=digest)

    @property
    def dim(self) -> int:
        return self.y.shape[1]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def _check_plausible(y: np.ndarray, at) -> None:
    """A pose demo's positions within MAX_REACH_M of the base and its gripper within GRIPPER_RANGE."""
    reach = np.linalg.norm(y[:, :3], axis=1)
    far = np.flatnonzero(reach > MAX_REACH_M)
    if far.size:
        i = far[0]
        position = ", ".join(f"{v:.6g}" for v in y[i, :3])
        raise DemoError(f"{at(i)}: position [{position}] is {reach[i]:.3g} m from the arm's base, more "
                        f"than {MAX_REACH_M} m (the arm reaches about 0.7 m; positions are in metres)")
    low, high = GRIPPER_RANGE
    bad = np.flatnonzero((y[:, 7] < low) | (y[:, 7] > high))
    if bad.size:
        raise DemoError(f"{at(bad[0])}: gripper {y[bad[0], 7]:g} is outside {low:g} (closed) .. {high:g} (open)")


def _unit_quaternions(q: np.ndarray, at) -> np.ndarray:
    """Normalise near-unit quaternions and put them in one hemisphere; far-from-unit ones are errors."""
    norms = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUAT_NORM_TOL)
    if bad.size:
        raise DemoError(f"{at(bad[0])}: quaternion norm {norms[bad[0]]:.3f} is far from 1")
    return continuous_quaternions(q / norms[:, None])


def read_demo_bytes(path: str | Path) -> bytes:
    """A demonstration file's bytes (a regular file of at most MAX_CSV_BYTES); DemoError naming it."""
    try:
        return read_bytes(path, MAX_CSV_BYTES)
    except OSError as exc:
        raise DemoError(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_csv(path: str | Path) -> Demo:
    """Read one pose CSV (header `t,x,y,z,qx,qy,qz,qw,gripper`, any column order, extra columns ignored)."""
    path = Path(path)
    name = str(path)
    raw = read_demo_bytes(path)
    try:
        text = raw.decode("utf-8-sig")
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
        values.append(sample)
        lines.append(lineno)
    if len(values) < MIN_ROWS:
        raise DemoError(f"{name}:{lines[-1] if lines else 1}: {len(values)} data rows, at least {MIN_ROWS} needed")
    data = np.array(values)
    demo = Demo.from_arrays(data[:, 0], data[:, 1:], pose=True, source=name, lines=lines)
    return Demo(t=demo.t, y=demo.y, pose=True, source=name, sha256=hashlib.sha256(raw).hexdigest())


CORRECTION_MARK = "_correction_"   # a run's corrections are kept as SKILL_correction_NNN.csv (`run --corrections`)


def is_correction(demo: Demo) -> bool:
    """Whether `demo` is a person's correction of a run (its file is named SKILL_correction_NNN.csv)."""
    return CORRECTION_MARK in Path(demo.source).name


def weighted(demos: list[Demo], weight: int = 1) -> list[Demo]:
    """The demonstrations as a model is fitted on them: each correction `weight` times, the others once.
    The default counts a correction as a demonstration: weighted as much as all of PICK's eight together,
    three corrections in one cell made PICK by BC succeed there, and every other cell of the wide layout
    fail (docs/teach.md)."""
    return [d for d in demos for _ in range(weight if is_correction(d) else 1)]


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
