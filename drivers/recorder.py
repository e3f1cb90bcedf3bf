"""Demonstration recording: TCP pose and gripper sampled at a fixed rate into a CSV, written atomically.

CSV header `t,x,y,z,qx,qy,qz,qw,gripper` (s, m, xyzw quaternion kept in one hemisphere, vendor units).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from bt_runtime.util.fileio import atomic_open

from .robot import RobotError

INSERTED_DEPTH = 0.025   # m: an insert demonstration counts when the peg's bottom went this far into the hole

HEADER = ("t", "x", "y", "z", "qx", "qy", "qz", "qw", "gripper")


class Recording:
    """Rows of samples taken from `robot.sample()` (a fresh measurement, timed when it was taken); time
    starts at 0 at the first sample."""

    def __init__(self, robot):
        self.robot = robot
        self.rows: list[list[float]] = []
        self._t0: float | None = None

    def sample(self) -> None:
        s = self.robot.sample()
        if self._t0 is None:
            self._t0 = s.time
        q = np.asarray(s.orientation, dtype=float)
        if self.rows and np.dot(q, self.rows[-1][4:8]) < 0:
            q = -q
        self.rows.append([s.time - self._t0, *np.asarray(s.position, dtype=float), *q, float(s.gripper)])


def write_csv(path: str | os.PathLike, rows) -> Path:
    """Write rows under HEADER to `path` via a temporary file in the same folder and a rename."""
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(HEADER)
        for row in rows:
            writer.writerow([f"{row[0]:.4f}", *(f"{v:.6f}" for v in row[1:8]), f"{row[8]:.1f}"])
    return path


def record_sim(skill: str, out_dir, count: int = 8, seed: int = 0, rate: float = 100.0,
               log=print) -> list[Path]:
    """Record `count` scripted demonstrations of `skill` in the MuJoCo cell, scene and teacher seeded by
    `seed`, `seed + 1`, ...; a seed whose demonstration is refused by the limits or fails (object not
    held, nothing poured) is reported and skipped. Returns the files written (`<skill>_<seed>.csv`)."""
    from .sim import CONTROL_DT, SimCell, SimRobot
    from .sim.teacher import SCENES, SKILLS, Teacher, run_steps

    if skill not in SKILLS:
        raise ValueError(f"unknown skill '{skill}'; the teacher knows {', '.join(SKILLS)}")
    period = max(CONTROL_DT, round(1.0 / rate / CONTROL_DT) * CONTROL_DT)
    cell = SimCell(SCENES.get(skill))
    robot = SimRobot(cell)
    written = []
    demo_seed = seed
    while len(written) < count and demo_seed < seed + 4 * count:
        cell.reset(demo_seed)
        robot.reset()
        teacher = Teacher(cell, np.random.default_rng(demo_seed))
        recording = Recording(robot)
        try:
            setup, steps = teacher.demo(skill, robot)
            run_steps(robot, cell, setup, None, period)
            recording.sample()
            run_steps(robot, cell, steps, recording.sample, period)
        except (RobotError, RuntimeError) as exc:
            log(f"seed {demo_seed}: skipped ({exc})")
            demo_seed += 1
            continue
        failure = _failure(skill, cell)
        if failure:
            log(f"seed {demo_seed}: skipped ({failure})")
        else:
            path = write_csv(Path(out_dir) / f"{skill}_{demo_seed:03d}.csv", recording.rows)
            extra = f", {cell.in_glass} drops in the glass, {cell.spilled} spilled" if skill == "pour" else ""
            log(f"{path}: {len(recording.rows)} samples, {recording.rows[-1][0]:.1f} s{extra}")
            written.append(path)
        demo_seed += 1
    return written


def _failure(skill: str, cell) -> str | None:
    held = cell.held()
    if skill in ("place", "insert"):
        if held:
            return f"still holding {held}"
        depth, off, _ = (0.0, 0.0, 0.0) if skill == "place" else cell.insertion("peg", "hole_block")
        return None if depth > INSERTED_DEPTH else f"the peg is {1000 * depth:.1f} mm in the hole, {1000 * off:.1f} mm off"
    if held is None:
        return "the object was dropped"
    if skill == "pour" and cell.in_glass == 0:
        return "nothing reached the glass"
    return None


def record_robot(robot, out_path, rate: float = 100.0, stop=None, log=print) -> Path:
    """Free-drive recording on a real arm: sample at `rate` until `stop()` is true or Ctrl-C.

    The driver must offer `free_drive(enabled: bool)` (mode 2 on the xArm)."""
    import time

    recording = Recording(robot)
    robot.free_drive(True)
    log("free drive on: guide the arm; Ctrl-C ends the demonstration")
    try:
        next_t = time.monotonic()
        while stop is None or not stop():
            recording.sample()
            next_t += 1.0 / rate
            time.sleep(max(0.0, next_t - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        robot.free_drive(False)
    return write_csv(out_path, recording.rows)
