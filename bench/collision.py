"""Self-collision and table check of joint paths (drivers/collision.py) against plain MuJoCo colliding every
sample, in the same run.

Baseline: the arm's MJCF with every geom colliding (contype and conaffinity 1, MuJoCo's own broadphase, its
parent filter off as in ours), the same table plane and the same excluded body pairs (`<exclude>`), each
geom's margin the clearance; `mj_kinematics` and `mj_collision` at every sample until one has a contact
within its margin. Ours: `CollisionChecker.first_contact`, which collides the middle sample of each window of
32 with the pairs' margins widened by how far they may move within it, and finer windows only where that
finds a contact. Both must find the same first contact. Paths at 100 Hz: a smooth path moving all six joints around HOME
(tests/drivers/test_ik_path.py's `wavy`) cut to 100, 1000 and 6000 samples; the demonstrations in
data/demos solved from HOME and straight moves from HOME to the cell's objects and back (the paths
tests/drivers/test_collision.py checks are clear); and the worst case,
fingertips grazing the table 3.5 mm over its margin for 6000 samples (nearly every sample collided).
Prints the best of several runs (ms, in all and per path for ours), the ratio baseline / ours, how many
samples ours collided (windows included) and what building each costs (once per process).

    OMP_NUM_THREADS=1 .venv/bin/python bench/collision.py
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "drivers")]

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from test_collision import cell_move, cell_poses, demo_paths, solve  # noqa: E402
from test_ik_path import wavy  # noqa: E402
from timing import best  # noqa: E402  (bench/timing.py)

from drivers import collision  # noqa: E402


class Baseline:
    """Every sample collided by MuJoCo on the whole model (see the module's docstring)."""

    def __init__(self, checker: collision.CollisionChecker):
        spec = mujoco.MjSpec.from_file(str(collision.MJCF))
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
        for geom in spec.geoms:
            geom.contype, geom.conaffinity, geom.margin = 1, 1, checker.margin
        spec.worldbody.add_geom(name=collision.TABLE, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                                margin=checker.margin)
        for a, b in checker.excluded:
            spec.add_exclude(bodyname1=a, bodyname2=b)
        self.model, self.checker = spec.compile(), checker
        self.data = mujoco.MjData(self.model)

    def first_contact(self, q, gripper) -> int | None:
        m, d, threshold = self.model, self.data, self.checker._threshold
        for i, row in enumerate(self.checker._qpos(q, gripper)):
            d.qpos[:] = row
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            if d.ncon and np.any(d.contact.dist < threshold[d.contact.geom1, d.contact.geom2]):
                return i
        return None


def grazing(samples: int = 6000) -> np.ndarray:
    """Tool down, fingertips 5.5 mm over the table (the table margin is 2 mm), sweeping x back and forth."""
    t = 0.01 * np.arange(samples)
    position = np.stack([0.4 + 0.08 * np.sin(0.8 * t), 0.05 * np.sin(0.5 * t), np.full(samples, 0.0185)], axis=1)
    return solve(position, np.tile([1.0, 0, 0, 0], (samples, 1)))


def collided(checker, q, g) -> int:
    """How many samples first_contact collides on this path."""
    count, collide = [0], checker._collide
    checker._collide = lambda *args: (count.__setitem__(0, count[0] + 1), collide(*args))
    try:
        checker.first_contact(q, g)
    finally:
        del checker._collide
    return count[0]


def main() -> None:
    t0 = time.perf_counter()
    checker = collision.CollisionChecker()
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    baseline = Baseline(checker)
    t_base = time.perf_counter() - t0
    print(f"build: the checker {t_ours * 1e3:.1f} ms (MJCF, {collision.SAMPLES} configurations for the "
          f"exclusions, three compiles), the baseline's model {t_base * 1e3:.1f} ms")
    long = solve(*wavy(60.0)[1:])
    cases = [(f"wavy {n}", [(long[:n], 850.0)]) for n in (100, 1000, 6000)]
    cases += [("demos (all)", [(q, opening) for _, q, opening in demo_paths()]),
              ("HOME to the objects and back (all)", [(cell_move(name), 850.0) for name in cell_poses()]),
              ("grazing the table 6000 (worst case)", [(grazing(), 850.0)])]
    print(f"{'path':38s} {'paths':>5s} {'samples':>8s} {'collided':>8s} {'baseline ms':>11s} {'ours ms':>8s} "
          f"{'per path':>8s} {'ratio':>6s}")
    for name, paths in cases:
        samples = sum(len(q) for q, _ in paths)
        repeat = 3 if samples > 5000 else 10
        t_b, found_b = best(lambda paths=paths: [baseline.first_contact(q, g) for q, g in paths], repeat)
        t_o, found_o = best(lambda paths=paths: [checker.first_contact(q, g) for q, g in paths], repeat)
        assert found_b == [None if c is None else c.sample for c in found_o], name
        n = sum(collided(checker, q, g) for q, g in paths)
        print(f"{name:38s} {len(paths):5d} {samples:8d} {n:8d} {t_b * 1e3:11.2f} {t_o * 1e3:8.2f} "
              f"{t_o / len(paths) * 1e3:8.2f} {t_b / t_o:6.1f}")


if __name__ == "__main__":
    main()
