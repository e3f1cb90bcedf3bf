"""The scene check of joint paths (drivers/scene_check.py) against a plain MuJoCo collision query over the
same samples, on the paths a run really checks.

The paths: every call of `scene_check.check` in a stepped run of a tree (default trees/pour_drink.yaml
--seed 1, the arguments after the script's name are `bt-runtime run`'s), each with the scene it was
checked against (the located objects, the held bottle). Baseline: the same compiled scene model, the
obstacles placed, every pair at its clearance, `mj_kinematics` and `mj_collision` at every sample until one
has a contact the rules do not allow (the same rules, `allowed_contacts`). Ours: `scene_check.check` as the
drivers call it (the model taken from its cache, the rules, the windowed search of drivers/collision.py).
Both must find the same first contact (none in a run that succeeds). Also timed: building a scene model
(once per set of obstacle shapes and held pose), and ours with three obstacles added (a scene three times
as full). Prints the best of several runs (ms in all and per path) and the ratio baseline / ours.

    OMP_NUM_THREADS=1 .venv/bin/python bench/scene_check.py
    OMP_NUM_THREADS=1 .venv/bin/python bench/scene_check.py trees/pick_and_place.yaml --seed 2
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from timing import best  # noqa: E402  (bench/timing.py)

from bt_runtime.cli import main as cli  # noqa: E402
from drivers import collision, scene_check  # noqa: E402
from drivers.robot import TrajectoryRefused  # noqa: E402

RUN = ["run", "trees/pour_drink.yaml", "--seed", "1"]


def record(args: list[str]) -> list[tuple]:
    """The arguments of every scene check the run makes."""
    calls, check = [], scene_check.check

    def recording(*a):
        calls.append(a)
        return check(*a)
    scene_check.check = recording
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
            cli.main(args)
    finally:
        scene_check.check = check
    return calls


def every_sample(q, opening, t, position, scene) -> int | None:
    """The first sample with a contact the rules do not allow, colliding every sample (the baseline)."""
    checker = collision.shared()
    model = scene_check._model(tuple(o.key() for o in scene.obstacles), scene_check._held_key(scene.held))
    geometry = model.geometry
    allowed = scene_check.allowed_contacts(model.roles, position, scene)
    m, d = geometry.take()
    try:
        scene_check._place(model, scene, m)
        m.pair_margin[:] = geometry.pair_threshold
        for i, row in enumerate(checker._qpos(q, opening)):
            d.qpos[:] = row
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            if d.ncon:
                geom = d.contact.geom
                if np.any(~allowed[i, geometry.pair_index[geom[:, 0], geom[:, 1]]]):
                    return i
    finally:
        geometry.pool.put((m, d))
    return None


def ours(q, opening, t, position, scene) -> int | None:
    try:
        scene_check.check(q, opening, t, position, scene)
    except TrajectoryRefused as exc:
        return int(str(exc).split()[1])
    return None


def fuller(scene):
    """The scene with three more obstacles, out of the way (far behind the base)."""
    extra = tuple(scene_check.Obstacle(f"extra_{i}", "box", 0.05, 0.1, np.array([-0.5, -0.3 + 0.3 * i, 0.05]),
                                       np.array([0, 0, 0, 1.0])) for i in range(3))
    return replace(scene, obstacles=scene.obstacles + extra)


def main() -> None:
    args = ["run", *sys.argv[1:]] if len(sys.argv) > 1 else RUN
    calls = record(args)
    print(f"{' '.join(args)}: {len(calls)} paths checked against the scene, "
          f"{sum(len(c[0]) for c in calls)} samples, up to {max(len(c[4].obstacles) for c in calls)} obstacles")
    scene_check._model.cache_clear()
    t0 = time.perf_counter()
    for c in calls:
        scene = c[4]
        scene_check._model(tuple(o.key() for o in scene.obstacles), scene_check._held_key(scene.held))
    builds = scene_check._model.cache_info().currsize
    print(f"build: {builds} scene models in {(time.perf_counter() - t0) * 1e3:.1f} ms "
          f"({(time.perf_counter() - t0) * 1e3 / builds:.1f} ms each)")
    cases = [("the run's paths", calls), ("the 5 longest", sorted(calls, key=lambda c: -len(c[0]))[:5]),
             ("with 3 more obstacles", [(*c[:4], fuller(c[4])) for c in calls])]
    for _, paths in cases[2:]:
        for c in paths:   # built before timing
            scene_check._model(tuple(o.key() for o in c[4].obstacles), scene_check._held_key(c[4].held))
    print(f"{'paths':24s} {'paths':>5s} {'samples':>8s} {'baseline ms':>11s} {'ours ms':>8s} {'per path':>8s} "
          f"{'ratio':>6s}")
    for name, paths in cases:
        samples = sum(len(c[0]) for c in paths)
        t_b, found_b = best(lambda paths=paths: [every_sample(*c) for c in paths], 3)
        t_o, found_o = best(lambda paths=paths: [ours(*c) for c in paths], 5)
        assert found_b == found_o, (name, found_b, found_o)
        print(f"{name:24s} {len(paths):5d} {samples:8d} {t_b * 1e3:11.2f} {t_o * 1e3:8.2f} "
              f"{t_o / len(paths) * 1e3:8.2f} {t_b / t_o:6.1f}")


if __name__ == "__main__":
    main()
