"""Tick durations of `make demo`: the distribution, and the largest ticks with the node that ran.

Runs `bt-runtime run` in this process with the demo's arguments (or those given after the script's name),
timing every `tree.tick()` and every physics step between ticks (the stepped clock's `wait`, without the
real-time sleep). Baseline in the same run: the longest joint path checked (one `check_trajectory` with
IK) solved again sample by sample with the warm-started `kinematics.ik`, as it was before `ik_path`. Also
printed: the checks that ran on the tick thread (none should in real time), the motion planner's CPU.
Goal: the largest tick (tick plus the physics step after it) at most 20 ms. Wall and CPU (thread) time are
both printed: on a loaded machine a tick's wall time includes waiting for a core. What the wall time beyond
the CPU was is told for the largest ticks: the tick thread's voluntary context switches ("blocked": on the
GIL, which every MuJoCo step releases and must take back, or a lock), its involuntary ones ("preempted":
the kernel gave its core to another thread) and the CPU the process's other threads used meanwhile (by
name; "native" is the threads Python does not know: zenoh's, the renderer's). `--profile` also prints
where the largest ticks spent their time (cProfile, on the tick thread only; it slows every tick).

    python bench/ticks.py                       # make demo's run
    python bench/ticks.py trees/pick_and_place.yaml --seed 3
    python bench/ticks.py --profile             # and cProfile of the largest ticks
    python bench/ticks.py --switch 0.5          # with the GIL's switch interval at 0.5 ms (Python's default: 5)
    python bench/ticks.py --prepare-apart       # experiment: the sim's path timing and check in a worker process
"""

from __future__ import annotations

import cProfile
import heapq
import io
import os
import pstats
import resource
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bt_runtime.cli import main as cli  # noqa: E402
from bt_runtime.core.clock import SteppedClock  # noqa: E402
from bt_runtime.tree.loader import LoadedTree  # noqa: E402
from drivers import execution, kinematics  # noqa: E402
from drivers.sim import robot as sim_robot  # noqa: E402

GOAL_MS = 20.0   # issue 29: the largest tick in `make demo` under 20 ms
DEMO = ["trees/prepare_mixture_hrc.yaml", "--seed", "1", "--publish", "--realtime"]


def node_path(tree) -> str:
    """Root-to-tip names of the behaviour the tick ended in."""
    tip = tree.root.tip() or tree.root
    names = []
    while tip is not None:
        names.append(tip.name)
        tip = tip.parent
    return " > ".join(reversed(names[:-1])) or tree.root.name


@dataclass
class Span:
    """One timed stretch on the tick thread: wall and CPU seconds, the thread's voluntary and involuntary
    context switches, the CPU seconds of the process's other threads meanwhile (by name)."""

    wall: float
    cpu: float
    blocked: int
    preempted: int
    others: dict[str, float] = field(default_factory=dict)
    profile: cProfile.Profile | None = None


def thread_clocks() -> dict[str, int]:
    """The CPU clock of every other Python thread, by name (numbers dropped: one planner, one detector)."""
    me, clocks = threading.get_ident(), {}
    for thread in threading.enumerate():
        if thread.ident != me and thread.ident is not None:
            try:
                clocks[thread.name.rstrip("_0123456789") or thread.name] = time.pthread_getcpuclockid(thread.ident)
            except (OSError, AttributeError):   # ended meanwhile
                pass
    return clocks


def cpu_of(clocks: dict[str, int]) -> dict[str, float]:
    times = {}
    for name, clock in clocks.items():
        try:
            times[name] = time.clock_gettime(clock)
        except OSError:   # the thread ended
            times[name] = float("nan")
    return times


def timed(fn, profile: bool = False) -> tuple[object, Span]:
    """`fn()` and the Span it took."""
    clocks = thread_clocks()
    others, process = cpu_of(clocks), time.process_time()
    usage, cpu, t = resource.getrusage(resource.RUSAGE_THREAD), time.thread_time(), time.perf_counter()
    profiler = cProfile.Profile() if profile else None
    if profiler:
        profiler.enable()
    try:
        result = fn()
    finally:
        if profiler:
            profiler.disable()
        wall, cpu = time.perf_counter() - t, time.thread_time() - cpu
        after = resource.getrusage(resource.RUSAGE_THREAD)
        process = time.process_time() - process
        spent = {name: v - others[name] for name, v in cpu_of(clocks).items() if v == v and others[name] == others[name]}
        spent["native"] = max(0.0, process - cpu - sum(spent.values()))
    return result, Span(wall, cpu, after.ru_nvcsw - usage.ru_nvcsw, after.ru_nivcsw - usage.ru_nivcsw,
                        {k: v for k, v in spent.items() if v >= 5e-4}, profiler)


def instrument(profile: bool):
    """Patch the tick, the physics step and the sim's trajectory check to record their durations."""
    ticks, steps, checks = [], [], []
    tick, wait, check = LoadedTree.tick, SteppedClock.wait, sim_robot.check_trajectory

    def timed_tick(self, *a, **k):
        span = None
        try:
            _, span = timed(lambda: tick(self, *a, **k), profile)
        finally:
            if span is not None:
                ticks.append((span, node_path(self)))

    def timed_wait(self, period):
        steps.append(timed(lambda: wait(self, period))[1])

    def recorded_check(traj, limits, *a, **k):
        t, cpu = time.perf_counter(), time.thread_time()
        q = check(traj, limits, *a, **k)
        if q is not None:
            checks.append((time.perf_counter() - t, traj, k.get("q_start"),
                           threading.current_thread() is threading.main_thread(), time.thread_time() - cpu))
        return q

    LoadedTree.tick = timed_tick
    SteppedClock.wait = timed_wait
    sim_robot.check_trajectory = recorded_check
    return ticks, steps, checks


def waits(span: Span) -> str:
    """What a span's wall time beyond its CPU went to, as far as the kernel and the other threads tell."""
    others = ", ".join(f"{name} {ms * 1000:.1f}" for name, ms in sorted(span.others.items(), key=lambda x: -x[1]))
    return f"blocked {span.blocked}x, preempted {span.preempted}x" + (f"; others ran {others} ms" if others else "")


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


def profiles(ticks, keep: int = 8) -> None:
    """Drop the profiles of all but the `keep` largest ticks so far (a profile per tick is too much memory)."""
    largest = {id(span) for span, _ in heapq.nlargest(keep, ticks, key=lambda t: t[0].wall)}
    for span, _ in ticks:
        if span.profile is not None and id(span) not in largest:
            span.profile = None


def short(path: str, names: int = 4) -> str:
    parts = path.split(" > ")
    return " > ".join(parts if len(parts) <= names else ["...", *parts[-names:]])


def _apart(name: str, *args, **kwargs):
    """In the worker process: `drivers.execution.<name>(*args, **kwargs)`, a refusal returned to be raised again
    (a SceneCollision does not unpickle: its arguments are more than its message)."""
    try:
        return True, getattr(execution, name)(*args, **kwargs)
    except sim_robot.TrajectoryRefused as exc:
        return False, (type(exc), exc.args, exc.__dict__)


def prepare_apart():
    """Experiment: the simulated arm's timing and check of a path (`time_path`, `check_trajectory`), called
    off the tick thread, run in a worker process; the planner thread waits for it without the GIL."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("forkserver"))
    pool.submit(_apart, "Fit").result()   # the worker's imports, before the run

    def apart(name, local):
        def call(*args, **kwargs):
            if threading.current_thread() is threading.main_thread():
                return local(*args, **kwargs)
            done, value = pool.submit(_apart, name, *args, **kwargs).result()
            if done:
                return value
            kind, exc_args, state = value
            exc = kind.__new__(kind)
            exc.args, exc.__dict__ = exc_args, state
            raise exc
        return call
    sim_robot.time_path = apart("time_path", sim_robot.time_path)
    sim_robot.check_trajectory = apart("check_trajectory", sim_robot.check_trajectory)
    return pool


def main(argv: list[str]) -> int:
    profile = "--profile" in argv
    worker = prepare_apart() if "--prepare-apart" in argv else None
    args = [a for a in argv if a not in ("--profile", "--prepare-apart")]
    if args[:1] == ["--switch"]:   # the GIL's switch interval, ms
        sys.setswitchinterval(float(args[1]) / 1000)
        args = args[2:]
    args = args or DEMO
    ticks, steps, checks = instrument(profile)
    if profile:   # keep the profiles of the largest ticks only
        count = [0]
        tick = LoadedTree.tick

        def pruned(self, *a, **k):
            tick(self, *a, **k)
            count[0] += 1
            if count[0] % 200 == 0:
                profiles(ticks)
        LoadedTree.tick = pruned
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        code = cli.main(["run", *args, "--log", os.path.join(tmp, "run.jsonl")])
        wall = time.perf_counter() - started
    if worker is not None:
        worker.shutdown()
    if code != 0 or not ticks:
        print(f"the run failed (exit {code})", file=sys.stderr)
        return 1
    idle = Span(0.0, 0.0, 0, 0)
    steps = steps[:len(ticks)] + [idle] * (len(ticks) - len(steps))
    tick_ms, cpu_ms = (np.array([(s.wall, s.cpu) for s, _ in ticks]) * 1000).T
    step_ms, step_cpu_ms = (np.array([(s.wall, s.cpu) for s in steps]) * 1000).T
    gap_ms = tick_ms + step_ms
    print(f"bt-runtime run {' '.join(args)}: {len(ticks)} ticks, {wall:.1f} s wall, GIL switch interval "
          f"{sys.getswitchinterval() * 1000:g} ms")
    print(f"  load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores (wall times "
          "include waiting for a core; CPU times do not)")
    for name, ms in (("tick", tick_ms), ("tick CPU", cpu_ms), ("physics step", step_ms),
                     ("step CPU", step_cpu_ms), ("tick + step", gap_ms), ("CPU of both", cpu_ms + step_cpu_ms)):
        print(f"  {name:<13} median {np.median(ms):6.2f} ms  p99 {np.percentile(ms, 99):6.2f} ms  "
              f"max {ms.max():7.2f} ms")
    print("  largest ticks (tick + step after it), and what their wall time beyond the CPU went to:")
    for i in np.argsort(gap_ms)[::-1][:8]:
        print(f"    #{i:<6} {tick_ms[i]:7.2f} + {step_ms[i]:6.2f} ms (CPU {cpu_ms[i]:6.2f} + {step_cpu_ms[i]:5.2f})  "
              f"{short(ticks[i][1])}")
        print(f"            tick: {waits(ticks[i][0])}; step: {waits(steps[i])}")
    # a tick the kernel did not preempt (neither it nor its step) waited beyond its CPU for the GIL or a lock
    calm = np.array([not t.preempted and not s.preempted for (t, _), s in zip(ticks, steps, strict=True)])
    waited = gap_ms - cpu_ms - step_cpu_ms >= 5
    if calm.any():
        i = int(np.flatnonzero(calm)[np.argmax(gap_ms[calm])])
        print(f"  largest tick not preempted: {gap_ms[i]:.1f} ms ({cpu_ms[i] + step_cpu_ms[i]:.1f} ms CPU, blocked "
              f"{ticks[i][0].blocked + steps[i].blocked}x) {short(ticks[i][1])}; waiting 5 ms or more beyond the CPU: "
              f"{(waited & calm).sum()} of {calm.sum()} ticks not preempted, {(waited & ~calm).sum()} of "
              f"{(~calm).sum()} preempted")
    if checks:
        seconds, traj, q_start, _, _ = max(checks, key=lambda c: len(c[1].t))
        old, diff = baseline(traj, sim_robot.Limits(), q_start)
        print(f"  longest checked joint path: {len(traj.t)} samples, ik_path + checks {seconds * 1000:.1f} ms; "
              f"baseline sample by sample {old * 1000:.1f} ms; joint paths differ by at most {diff:.1e} rad")
        print(f"  joint paths checked: {len(checks)}, {sum(len(c[1].t) for c in checks)} samples, "
              f"{sum(c[0] for c in checks) * 1000:.0f} ms in all; on the tick thread: "
              f"{sum(c[3] for c in checks)} ({sum(c[0] for c in checks if c[3]) * 1000:.0f} ms)")
    planner = [t for t in threading.enumerate() if t.name.startswith("motion-planner")]
    if planner:
        print(f"  the motion planner's thread: {time.clock_gettime(time.pthread_getcpuclockid(planner[0].ident)):.2f} s "
              f"CPU in all, {sum(c[4] for c in checks if not c[3]):.2f} s of it in the checks")
    if profile:
        profiles(ticks, keep=3)
        for span, path in sorted((t for t in ticks if t[0].profile), key=lambda t: -t[0].wall):
            out = io.StringIO()
            pstats.Stats(span.profile, stream=out).sort_stats("cumulative").print_stats(20)
            print(f"\n== profile of a {span.wall * 1000:.1f} ms tick ({span.cpu * 1000:.1f} ms CPU), {short(path)}:")
            print(out.getvalue().split("\n\n", 1)[-1].strip("\n"))
    worst, worst_cpu = gap_ms.max(), (cpu_ms + step_cpu_ms).max()
    print(f"largest tick {worst:.1f} ms ({worst_cpu:.1f} ms CPU): "
          f"{'meets' if worst <= GOAL_MS else 'misses'} the goal of {GOAL_MS:g} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
