"""Evaluation in worker processes against serial evaluation, in the same run: wall time and speed-up.

The same trials (the trees given, seeds `--seed` ..) run as two `bt-runtime eval` commands, as a user
runs them: first `--workers 1` (the baseline), then `--workers N`. Each command's wall time counts
everything it does (imports, loading the models, every trial, the report); the per-trial results must be
identical, and the speed-up is serial wall / parallel wall. The busy share says how much of the
workers' time went into trials (the rest: each worker's start, importing the project and loading its
models, and the tail, when fewer trials than workers are left). Goal: a speed-up of at least 1.8 with 2
workers. Run it on a quiet machine: the load is printed before and after.

    python bench/eval_workers.py                          # pick_and_place and pour_drink, 10 seeds each
    python bench/eval_workers.py trees/collect_objects.yaml --trials 4 --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL = 1.8
DEFAULT_TREES = ["trees/pick_and_place.yaml", "trees/pour_drink.yaml"]


def _timed(trees: list[str], trials: int, seed: int, workers: int) -> tuple[float, list[dict]]:
    """Wall time of one `bt-runtime eval` command and its reports."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        command = [sys.executable, "-m", "bt_runtime", "eval", *trees, "--trials", str(trials),
                   "--seed", str(seed), "--workers", str(workers), "--json", str(out)]
        started = time.perf_counter()
        subprocess.run(command, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        elapsed = time.perf_counter() - started
        report = json.loads(out.read_text())
    return elapsed, report.get("evaluations", [report])


def _outcomes(reports: list[dict]) -> list:
    """What the trials found, without how long they took."""
    return [(r["task"], r["results"], r["failures"], round(r["sim_time_per_trial"], 9)) for r in reports]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=DEFAULT_TREES)
    parser.add_argument("--trials", type=int, default=10, help="seeds per tree (default 10)")
    parser.add_argument("--seed", type=int, default=3000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    n = len(args.trees) * args.trials
    print(f"load before: {os.getloadavg()[0]:.2f}; {n} trials ({', '.join(args.trees)}, seeds {args.seed}..)")
    serial, serial_reports = _timed(args.trees, args.trials, args.seed, 1)
    parallel, parallel_reports = _timed(args.trees, args.trials, args.seed, args.workers)
    in_trials = sum(r["wall_time_per_trial"] * r["trials"] for r in parallel_reports)
    busy = in_trials / (args.workers * parallel)
    same = _outcomes(serial_reports) == _outcomes(parallel_reports)
    print(f"serial:        {serial:7.1f} s wall, {serial / n:5.2f} s per trial (baseline)")
    print(f"{args.workers} workers:     {parallel:7.1f} s wall, {parallel / n:5.2f} s per trial, workers busy "
          f"{100 * busy:.0f} % of the run")
    print(f"speed-up:      {serial / parallel:7.2f} (goal {GOAL}); results identical: {same}")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
