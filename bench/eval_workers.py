"""Evaluation in worker processes against serial evaluation, in the same run: wall time and speed-up.

The same trials (the trees given, seeds `--seed` ..) run first one after the other in this process
(the baseline), then in `--workers` processes (`drivers.evaluation.trials.evaluate_all`); the per-trial
results must be identical (the wall times aside), and the speed-up is serial wall / parallel wall.
The run's wall time includes starting the workers (each imports the project and loads its models)
and the tail, when fewer trials than workers are left; the busy share says how much of the workers'
time went into trials. Goal: a speed-up of at least 1.8 with 2 workers. Run it on a quiet machine:
the load is printed before and after.

    python bench/eval_workers.py                          # pick_and_place and pour_drink, 10 seeds each
    python bench/eval_workers.py trees/collect_objects.yaml --trials 4 --workers 2
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bt_runtime.treefile import read_tree  # noqa: E402
from drivers.evaluation.trials import evaluate_all  # noqa: E402

GOAL = 1.8
DEFAULT_TREES = ["trees/pick_and_place.yaml", "trees/pour_drink.yaml"]


def _timed(settings, trials: int, seed: int, workers: int):
    started = time.perf_counter()
    reports = evaluate_all(settings, trials, seed, workers=workers)
    return time.perf_counter() - started, reports


def _outcomes(reports) -> list:
    """What a trial found, without how long it took."""
    return [(r.task, t.seed, t.success, t.subtasks, t.causes, t.tree_status, round(t.sim_time, 9))
            for r in reports for t in r.trials]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=DEFAULT_TREES)
    parser.add_argument("--trials", type=int, default=10, help="seeds per tree (default 10)")
    parser.add_argument("--seed", type=int, default=3000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    settings = [(read_tree(path), {}, {}) for path in args.trees]
    n = len(settings) * args.trials
    print(f"load before: {os.getloadavg()[0]:.2f}; {n} trials ({', '.join(args.trees)}, seeds {args.seed}..)")
    serial, serial_reports = _timed(settings, args.trials, args.seed, 1)
    parallel, parallel_reports = _timed(settings, args.trials, args.seed, args.workers)
    busy = sum(t.wall_time for r in parallel_reports for t in r.trials) / (args.workers * parallel)
    same = _outcomes(serial_reports) == _outcomes(parallel_reports)
    print(f"serial:        {serial:7.1f} s wall, {serial / n:5.2f} s per trial (baseline)")
    print(f"{args.workers} workers:     {parallel:7.1f} s wall, {parallel / n:5.2f} s per trial, workers busy "
          f"{100 * busy:.0f} % of the run")
    print(f"speed-up:      {serial / parallel:7.2f} (goal {GOAL}); results identical: {same}")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
