"""Self-collision and table check of joint paths (drivers/collision.py) against plain MuJoCo colliding every
sample, in the same run.

Baseline: the arm's MJCF with every geom colliding (contype and conaffinity 1, MuJoCo's own broadphase and
parent filter), the same table plane and the same excluded body pairs (`<exclude>`), each geom's margin the
clearance; `mj_kinematics` and `mj_collision` at every sample until one has a contact within its margin.
Ours: `CollisionChecker.first_contact`, which collides only the samples its motion bound does not certify.
Both must find the same first contact. Paths at 100 Hz: a smooth path moving all six joints around HOME
(tests/drivers/test_ik_path.py's `wavy`) cut to 100, 1000 and 6000 samples; the demonstrations in
data/demos solved from HOME; straight moves from HOME to the cell's objects and back; and the worst case,
fingertips grazing the table 3.5 mm over its margin for 6000 samples (nearly every sample collided).
Prints the best of several runs per path, the ratio baseline / ours and how many samples ours collided,
and what building each costs (once per process).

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
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from drivers import Limits, collision, kinematics  # noqa: E402
from drivers.execution import plan_move  # noqa: E402
from skills.demos import read_csv  # noqa: E402

HOME = kinematics.HOME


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


def wavy(seconds: float, dt: float = 0.01) -> np.ndarray:
    t = np.arange(0.0, seconds, dt)
    p0, o0 = kinematics.fk(HOME)
    position = p0 + np.stack([0.08 * np.sin(0.5 * t), 0.1 * np.sin(0.7 * t), 0.05 * np.sin(2 * t)], axis=1)
    turn = Rotation.from_rotvec(np.stack([0.3 * np.sin(0.6 * t), 0.2 * np.sin(0.4 * t), 0.5 * np.sin(0.3 * t)], axis=1))
    return kinematics.ik_path(position, (turn * Rotation.from_quat(o0)).as_quat(), HOME)


def solved(position, orientation, q_start=HOME) -> np.ndarray:
    """ik_path from q_start, warm-started at ik's solution of the first pose (the same path, faster)."""
    return kinematics.ik_path(position, orientation, kinematics.ik(position[0], orientation[0], q_start))


def demos() -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for path in sorted((ROOT / "data" / "demos").glob("*/*.csv")):
        demo = read_csv(path)
        out.append((solved(demo.y[:, :3], demo.y[:, 3:7]), demo.y[:, 7]))
    return out


def cell_moves() -> list[tuple[np.ndarray, float]]:
    """HOME to over each cube, the basket, the tray and the bottles' and glass's places, tool down, and back."""
    home = kinematics.fk(HOME)
    out = []
    for x, y in ((0.35, -0.15), (0.42, -0.22), (0.3, -0.28), (0.45, 0.28), (0.52, -0.05), (0.28, 0.1),
                 (0.28, 0.2), (0.55, 0.1)):
        goal = (np.array([x, y, 0.05]), np.array([1.0, 0, 0, 0]))
        there, back = plan_move(home, goal, Limits()), plan_move(goal, home, Limits())
        q = solved(there.position, there.orientation)
        out.append((np.vstack([q, solved(back.position, back.orientation, q[-1])]), 850.0))
    return out


def grazing(samples: int = 6000) -> np.ndarray:
    """Tool down, fingertips 5.5 mm over the table (the table margin is 2 mm), sweeping x back and forth."""
    t = 0.01 * np.arange(samples)
    position = np.stack([0.4 + 0.08 * np.sin(0.8 * t), 0.05 * np.sin(0.5 * t), np.full(samples, 0.0185)], axis=1)
    return solved(position, np.tile([1.0, 0, 0, 0], (samples, 1)))


def best(fn, repeat: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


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
          f"exclusions, two compiles), the baseline's model {t_base * 1e3:.1f} ms")
    long = wavy(60.0)
    cases = [(f"wavy {n}", [(long[:n], 850.0)]) for n in (100, 1000, 6000)]
    cases += [("demos (all)", demos()), ("HOME to the objects and back (all)", cell_moves()),
              ("grazing the table 6000 (worst case)", [(grazing(), 850.0)])]
    print(f"{'path':38s} {'paths':>5s} {'samples':>8s} {'collided':>8s} {'baseline ms':>11s} {'ours ms':>8s} "
          f"{'ratio':>6s}")
    for name, paths in cases:
        samples = sum(len(q) for q, _ in paths)
        repeat = 3 if samples > 5000 else 10
        t_b, found_b = best(lambda paths=paths: [baseline.first_contact(q, g) for q, g in paths], repeat)
        t_o, found_o = best(lambda paths=paths: [checker.first_contact(q, g) for q, g in paths], repeat)
        assert found_b == [None if c is None else c.sample for c in found_o], name
        n = sum(collided(checker, q, g) for q, g in paths)
        print(f"{name:38s} {len(paths):5d} {samples:8d} {n:8d} {t_b * 1e3:11.2f} {t_o * 1e3:8.2f} {t_b / t_o:6.1f}")


if __name__ == "__main__":
    main()
