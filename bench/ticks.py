"""Tick durations of `make demo`: the distribution, and the largest ticks with the node that ran.

Runs `bt-runtime run` in this process with the demo's arguments (or those given after the script's name),
timing every `tree.tick()` and every physics step between ticks (the stepped clock's `wait`, without the
real-time sleep). Baseline in the same run: the longest joint path checked (one `check_trajectory` with
IK) solved again sample by sample with the warm-started `kinematics.ik`, as it was before `ik_path`.
Goal: the largest tick (tick plus the physics step after it) at most 50 ms. Wall and CPU (thread) time are
both printed: on a loaded machine a tick's wall time includes waiting for a core.

    python bench/ticks.py                       # make demo's run
    python bench/ticks.py trees/pick_and_place.yaml --seed 3
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import py_trees  # noqa: E402

from bt_runtime.cli import main as cli  # noqa: E402
from bt_runtime.core.clock import SteppedClock  # noqa: E402
from drivers import execution, kinematics  # noqa: E402
from drivers.sim import robot as sim_robot  # noqa: E402

GOAL_MS = 50.0
DEMO = ["trees/prepare_mixture_hrc.yaml", "--seed", "1", "--publish", "--realtime"]


def node_path(tree) -> str:
    """Root-to-tip names of the behaviour the tick ended in."""
    tip = tree.root.tip() or tree.root
    names = []
    while tip is not None:
        names.append(tip.name)
        tip = tip.parent
    return " > ".join(reversed(names[:-1])) or tree.root.name


def instrument():
    """Patch the tick, the physics step and the sim's trajectory check to record their durations."""
    ticks, steps, checks = [], [], []
    tick, wait, check = py_trees.trees.BehaviourTree.tick, SteppedClock.wait, sim_robot.check_trajectory

    def timed_tick(self, *a, **k):
        t, cpu = time.perf_counter(), time.thread_time()
        try:
            return tick(self, *a, **k)
        finally:
            ticks.append((time.perf_counter() - t, time.thread_time() - cpu, node_path(self)))

    def timed_wait(self, period):
        t, cpu = time.perf_counter(), time.thread_time()
        wait(self, period)
        steps.append((time.perf_counter() - t, time.thread_time() - cpu))

    def recorded_check(traj, limits, *a, **k):
        t = time.perf_counter()
        q = check(traj, limits, *a, **k)
        if q is not None:
            checks.append((time.perf_counter() - t, traj, k.get("q_start")))
        return q

    py_trees.trees.BehaviourTree.tick = timed_tick
    SteppedClock.wait = timed_wait
    sim_robot.check_trajectory = recorded_check
    return ticks, steps, checks


def baseline(traj, limits, q_start) -> tuple[float, float]:
    """Seconds to solve `traj` sample by sample (warm-started ik) and the largest joint difference (rad)
    from the joint path `ik_path` gives."""
    path = execution.as_path(traj)
    t = time.perf_counter()
    q, q_prev = np.empty((len(path.t), 6)), q_start
    for i in range(len(path.t)):
        q[i] = q_prev = kinematics.ik(path.position[i], path.orientation[i], q_prev)
    seconds = time.perf_counter() - t
    return seconds, float(np.abs(q - kinematics.ik_path(path.position, path.orientation, q_start)).max())


def main(argv: list[str]) -> int:
    args = argv or DEMO
    ticks, steps, checks = instrument()
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        code = cli.main(["run", *args, "--log", os.path.join(tmp, "run.jsonl")])
        wall = time.perf_counter() - started
    if code != 0 or not ticks:
        print(f"the run failed (exit {code})", file=sys.stderr)
        return 1
    tick_ms = np.array([d for d, _, _ in ticks]) * 1000
    cpu_ms = np.array([c for _, c, _ in ticks]) * 1000
    step_ms, step_cpu_ms = (np.array(steps[:len(ticks)] + [(0.0, 0.0)] * (len(ticks) - len(steps))).T * 1000)
    gap_ms = tick_ms + step_ms
    print(f"bt-runtime run {' '.join(args)}: {len(ticks)} ticks, {wall:.1f} s wall")
    print(f"  load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores (wall times "
          "include waiting for a core; CPU times do not)")
    for name, ms in (("tick", tick_ms), ("tick CPU", cpu_ms), ("physics step", step_ms),
                     ("step CPU", step_cpu_ms), ("tick + step", gap_ms), ("CPU of both", cpu_ms + step_cpu_ms)):
        print(f"  {name:<13} median {np.median(ms):6.2f} ms  p99 {np.percentile(ms, 99):6.2f} ms  "
              f"max {ms.max():7.2f} ms")
    print("  largest ticks (tick + step after it):")
    for i in np.argsort(gap_ms)[::-1][:8]:
        print(f"    #{i:<6} {tick_ms[i]:7.2f} + {step_ms[i]:6.2f} ms (CPU {cpu_ms[i]:6.2f} + {step_cpu_ms[i]:5.2f})  "
              f"{ticks[i][2]}")
    if checks:
        seconds, traj, q_start = max(checks, key=lambda c: len(c[1].t))
        old, diff = baseline(traj, sim_robot.Limits(), q_start)
        print(f"  longest checked joint path: {len(traj.t)} samples, ik_path + checks {seconds * 1000:.1f} ms; "
              f"baseline sample by sample {old * 1000:.1f} ms; joint paths differ by at most {diff:.1e} rad")
        print(f"  joint paths checked: {len(checks)}, {sum(len(c[1].t) for c in checks)} samples, "
              f"{sum(c[0] for c in checks) * 1000:.0f} ms in all")
    worst, worst_cpu = gap_ms.max(), (cpu_ms + step_cpu_ms).max()
    print(f"largest tick {worst:.1f} ms ({worst_cpu:.1f} ms CPU): "
          f"{'meets' if worst <= GOAL_MS else 'misses'} the goal of {GOAL_MS:g} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
