"""Soak: many simulated episodes in one process, and the memory they leave behind.

Each episode is what a long-running service does per task: a MuJoCo backend (cell, simulated arm,
services), the tree built on it, run to the end by the Runner with the flight recorder on, everything
closed. The tree moves the arm, closes and opens the gripper and waits (bench/soak_tree.yaml). The
baseline, in the same run, is the backend alone made and closed as often (MuJoCo's and the services'
share). Prints resident memory after a warm-up and at the end, the growth per episode, and the ratio
of the episodes' growth to the baseline's. Goal: under 10 MB of growth over 1000 episodes. With `--out`
the figures replace the soak section of that markdown file (docs/faults.md), so they come from here only.

    python bench/soak.py [--episodes 1000] [--warmup 20] [--out docs/faults.md]
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from py_trees.common import Status  # noqa: E402

from bt_runtime.cli.argtypes import positive_int  # noqa: E402
from bt_runtime.core.backend import make_backend  # noqa: E402
from bt_runtime.core.context import Context  # noqa: E402
from bt_runtime.observe.recorder import FlightRecorder  # noqa: E402
from bt_runtime.run.runner import Runner  # noqa: E402
from bt_runtime.tree.loader import build_tree  # noqa: E402
from bt_runtime.tree.treefile import read_tree  # noqa: E402

TREE = Path(__file__).with_name("soak_tree.yaml")
START, STOP = "<!-- soak: bench/soak.py -->", "<!-- end of the soak -->"  # the section --out replaces


def rss_mb() -> float:
    """Resident set size of this process, MB (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def episode(doc, seed: int, log: Path) -> None:
    backend = make_backend("sim", {"seed": seed, "headless": True, "tree": doc.name})
    try:
        tree = build_tree(doc, {}, Context(clock=backend.clock, services=backend.services, seed=seed,
                                                tick_hooks=backend.tick_hooks))
        result = Runner(tree, rate=50.0, time_limit=60.0, observers=[FlightRecorder(log)]).run()
        if result.status != Status.SUCCESS:
            raise SystemExit(f"episode {seed}: the soak tree ended {result.status.name} ({result.reason})")
    finally:
        backend.close()


def backend_only(seed: int) -> None:
    make_backend("sim", {"seed": seed, "headless": True, "tree": "soak"}).close()


def soak(step, episodes: int, warmup: int) -> tuple[float, float, float]:
    """(MB after warm-up, MB at the end, seconds per episode) of `episodes` calls of step(i)."""
    for i in range(warmup):
        step(i)
    gc.collect()
    before, started = rss_mb(), time.perf_counter()
    for i in range(warmup, warmup + episodes):
        step(i)
    gc.collect()
    return before, rss_mb(), (time.perf_counter() - started) / episodes


def report(episodes: int, baseline: tuple[float, float, float], run: tuple[float, float, float],
           load: tuple[float, float]) -> list[str]:
    """The soak's figures as markdown lines: both growths, per episode, the goal, and the machine's load."""
    (b0, b1, bt), (e0, e1, et) = baseline, run
    base, grow = b1 - b0, e1 - e0
    ratio = f"{grow / base:.2f}" if abs(base) > 0.05 else "n/a (the baseline grew less than 0.05 MB)"
    return [
        f"- episodes (tree run, recorded) x{episodes}: resident memory {e0:.1f} -> {e1:.1f} MB, growth "
        f"**{grow:+.2f} MB** ({grow * 1024 / episodes:+.1f} kB per episode), {et:.2f} s each",
        f"- baseline (the backend made and closed, no tree) x{episodes}: {b0:.1f} -> {b1:.1f} MB, growth "
        f"{base:+.2f} MB, {bt * 1000:.0f} ms each",
        f"- growth ratio episodes / baseline: {ratio}",
        f"- goal, under 10 MB over 1000 episodes: {'met' if grow * 1000 / episodes < 10 else 'NOT met'}",
        f"- load average (1 min) at the start and the end: {load[0]:.1f}, {load[1]:.1f} (2 cores)",
    ]


def write_section(path: Path, lines: list[str]) -> None:
    """Replace the text between the soak markers of `path` (checked before the run) with `lines`."""
    head, rest = path.read_text().split(START)
    path.write_text("\n".join([head + START, *lines, STOP]) + rest.split(STOP)[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=1000)
    parser.add_argument("--warmup", type=positive_int, default=20)
    parser.add_argument("--out", type=Path, help="write the figures into this markdown file's soak section")
    args = parser.parse_args()
    if args.out and not (args.out.is_file() and {START, STOP} <= set(args.out.read_text().splitlines())):
        parser.error(f"--out {args.out}: not a markdown file with a soak section (the lines {START} and {STOP})")
    doc = read_tree(TREE)
    log = Path(os.environ.get("TMPDIR", "/tmp")) / f"soak-{os.getpid()}.jsonl"
    load = os.getloadavg()[0]
    try:
        baseline = soak(backend_only, args.episodes, args.warmup)
        run = soak(lambda i: episode(doc, i, log), args.episodes, args.warmup)
    finally:
        log.unlink(missing_ok=True)
    lines = report(args.episodes, baseline, run, (load, os.getloadavg()[0]))
    print("\n".join(lines))
    if args.out:
        write_section(args.out, lines)


if __name__ == "__main__":
    main()
