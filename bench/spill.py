"""The robot's spill reading (NothingSpilt: perception/liquid.py's read_spill) against the simulator's ground
truth: pour_drink with its pour aimed off the glass by `--aims` (m along the base's x), on the cells of
`--seeds` at randomisation `--levels`; each look after a pour is one row (what lies on the table as puddles,
what fell off it, what the camera read). `--noise` adds Gaussian noise of that many mm to every depth
pixel the reading sees (the simulated depth camera has none).
Usage: python bench/spill.py [--seeds 3000 3001] [--levels 1 2] [--aims -0.05 0 0.03 0.04 0.06] [--noise 0]"""

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))   # the packages, not bench/skills.py

import numpy as np  # noqa: E402

import perception.nodes  # noqa: E402
import skills.nodes  # noqa: E402
from bt_runtime.core.backend import arrange_cell, make_backend  # noqa: E402
from bt_runtime.core.context import Context  # noqa: E402
from bt_runtime.run.runner import Runner  # noqa: E402
from bt_runtime.tree.loader import build_tree  # noqa: E402
from bt_runtime.tree.treefile import read_tree  # noqa: E402
from drivers.sim.liquid import ML_PER_DROP  # noqa: E402

TREE = ROOT / "trees" / "pour_drink.yaml"


def run(seed: int, level: int, aim: float, noise: float) -> list[tuple]:
    """(truth on the table mL, fallen off it mL, read mL, read rounded mL, share of the table seen) per look."""
    request, accept, read = skills.nodes.Skill._request, perception.nodes.NothingSpilt.accept, perception.nodes.NothingSpilt.read
    rng = np.random.default_rng(seed)

    def noisy(self, frame, axis, spec):
        depth = frame.depth + rng.normal(0.0, noise / 1000, frame.depth.shape).astype(frame.depth.dtype)
        return read(self, dataclasses.replace(frame, depth=depth), axis, spec)

    def aimed(self):
        r = request(self)
        return dataclasses.replace(r, goal=(r.goal[0] + [aim, 0.0, 0.0], r.goal[1])) if r.skill == "pour" else r

    looks: dict = {}   # a look that sees a spill reads each frame until it gives up: its last read counts

    def recorded(self, reading):
        _, spill = reading
        liquid = cell.liquid
        looks[id(self), self._until] = (liquid.on_table * ML_PER_DROP, (liquid.spilled - liquid.on_table) * ML_PER_DROP,
                                        spill.quantity, self._spilt(spill), spill.seen)
        return accept(self, reading)

    skills.nodes.Skill._request, perception.nodes.NothingSpilt.accept = aimed, recorded
    perception.nodes.NothingSpilt.read = noisy
    backend = make_backend("sim", {"seed": seed, "headless": True, "randomize": level})
    try:
        cell = backend.services["sim"]
        doc = read_tree(TREE)
        arrange_cell(backend, doc.setup, str(TREE))
        Runner(build_tree(doc, {}, Context(clock=backend.clock, services=backend.services, seed=seed)),
               rate=50, time_limit=300).run()
        return list(looks.values())
    finally:
        skills.nodes.Skill._request, perception.nodes.NothingSpilt.accept = request, accept
        perception.nodes.NothingSpilt.read = read
        backend.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[3000, 3001])
    parser.add_argument("--levels", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--aims", type=float, nargs="+", default=[-0.05, 0.0, 0.03, 0.04, 0.06])
    parser.add_argument("--noise", type=float, default=0.0, help="mm of depth noise (1 sigma)")
    args = parser.parse_args()
    started = time.perf_counter()
    errors, misses, false = [], 0, 0
    print("| level | seed | aim (m) | on the table (mL) | off it (mL) | read (mL) | reported (mL) | table seen |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for level in args.levels:
        for seed in args.seeds:
            for aim in args.aims:
                for truth, off, read, reported, seen in run(seed, level, aim, args.noise):
                    print(f"| {level} | {seed} | {aim:+.2f} | {truth:.1f} | {off:.1f} | {read:.1f} | {reported:.1f} | "
                          f"{100 * seen:.0f} % |")
                    misses += bool(truth and not reported)
                    false += bool(reported and not truth)
                    if truth:
                        errors.append((read - truth) / truth)
    e = np.array(errors)
    if len(e):
        print(f"\nspills: {len(e)}; read vs on the table: mean {100 * e.mean():+.1f} %, "
              f"worst {100 * e[np.argmax(np.abs(e))]:+.1f} %")
    print(f"spills not seen: {misses}; spills seen where there was none: {false}; "
          f"{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
