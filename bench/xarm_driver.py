"""The xArm driver through the real xarm-python-sdk against the emulated controller, on loopback.

1. Servo streaming at 150 Hz: the intervals between servo commands as the controller received them
   (p50 / p99 / max), against a baseline in the same run: the same wall-clock pacing loop with no SDK call;
   and the largest step between consecutive commands against the planned largest step. With and without
   a gripper column on the trajectory (gripper I/O in its own thread, in the servo slots).
2. Time from each injected fault, and from SIGINT to `bt-runtime run`, to the emulated arm at rest; the
   floor is the brake itself (the driver's jerk-limited stop within the limits, the controller's for a
   controller error).
3. pick_and_place "on the real arm" (`bt-runtime run ... --robot xarm`) for several seeds, judged by the
   simulation's ground truth.

    python bench/xarm_driver.py [--seeds 10] [--skip-tasks] [--out docs/xarm.md]

(Not named xarm.py: run as a script, that name would shadow the SDK's own package `xarm`.)
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench"), str(ROOT / "tests" / "drivers")]

import numpy as np  # noqa: E402
from xarm_emulated import emulated, next_host, servo_targets, wait, wait_until  # noqa: E402

from bt_runtime.bus.session import Bus  # noqa: E402
from bt_runtime.core.clock import WallClock  # noqa: E402
from bt_runtime.util.fileio import write_block  # noqa: E402
from drivers.evaluation.predicates import Placed  # noqa: E402
from drivers.execution import plan_move, stop_path  # noqa: E402
from drivers.robot import Limits  # noqa: E402
from drivers.xarm.emulator import XArmEmulator  # noqa: E402
from tests.bus.bus_fakes import free_port, loopback  # noqa: E402


def pacing_baseline(dt: float, n: int) -> np.ndarray:
    """The driver's pacing (sleep to the next deadline) with no SDK call: intervals (s)."""
    stamps, pacing = [], WallClock()
    for _ in range(n):
        stamps.append(time.monotonic())
        pacing.wait(dt)
    return np.diff(stamps)


def stream(with_gripper: bool) -> tuple[np.ndarray, float, float]:
    """Servo intervals (s), largest step (mm) and the planned largest step (mm) of one 0.25 m move."""
    with emulated() as (emulator, robot):
        emulator.controller.record_servo = True
        state = robot.state()
        goal = state.position + [0.25, 0.0, 0.0]
        path = plan_move((state.position, state.orientation), (goal, state.orientation), robot.limits, dt=robot.dt)
        if with_gripper:
            path.gripper = np.linspace(850.0, 100.0, len(path.t))
        planned = float(np.linalg.norm(np.diff(path.position, axis=0), axis=1).max()) * 1000
        wait(robot.execute(path), 20.0)
        times, targets = servo_targets(emulator)
    return np.diff(times), float(np.linalg.norm(np.diff(targets, axis=0), axis=1).max()), planned


def ms(x: float) -> str:
    return f"{1000 * x:.1f} ms"


def bench_streaming() -> list[tuple[str, str]]:
    """Rows: the servo command intervals at 150 Hz as the controller received them, against the pacing
    alone in the same run, and the largest step against the planned one."""
    dt = 1 / 150
    base = pacing_baseline(dt, 400)
    rows = []
    for gripper in (False, True):
        gaps, step, planned = stream(gripper)
        rows += [
            (f"servo command interval at 150 Hz (period 6.67 ms){', with a gripper column' if gripper else ''}",
             f"p50 {ms(np.median(gaps))}, p99 {ms(np.percentile(gaps, 99))}, max {ms(gaps.max())}; p99 "
             f"{np.percentile(gaps, 99) / np.percentile(base, 99):.2f} x the pacing alone (p99 {ms(np.percentile(base, 99))})"),
            ("largest step between servo commands" + (", with a gripper column" if gripper else ""),
             f"{step:.3f} mm, planned {planned:.3f} mm")]
    return rows


def brake_time(speed: float) -> float:
    return stop_path(np.zeros(3), [0, 0, 0, 1.0], [speed, 0, 0], np.zeros(3), Limits()).duration


def bench_faults() -> list[tuple[str, str]]:
    """Rows: from a fault mid-stream at 0.3 m/s to the emulated arm at rest, and how the motion ended."""
    rows = [("the driver's own brake from 0.3 m/s within the limits", ms(brake_time(0.3)))]
    for fault in ("stop()", "collision", "servo-speed", "close-command", "restart", "drop-reports"):
        rest, motion = fault_to_rest(fault)
        rows.append((f"to rest after {fault if fault == 'stop()' else '`' + fault + '`'} at 0.3 m/s",
                     f"{ms(rest)}; the motion {motion.status}"))
    return rows


def fault_to_rest(fault: str):
    """Seconds from `fault` (or stop()) in the middle of a 0.2 m stream to the arm at rest; the Motion."""
    with emulated() as (emulator, robot):
        state = robot.state()
        motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
        wait_until(lambda: motion.progress > 0.45, 5.0, "cruising")
        t0 = time.monotonic()
        if fault == "stop()":
            robot.stop()
        else:
            emulator.inject(fault)
        wait_until(lambda: emulator.rest_time(t0) is not None, 5.0, "rest")
        wait(motion, 5.0)
        return emulator.rest_time(t0) - t0, motion

def run_tree(host: str, port: int, seed: int, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", "trees/pick_and_place.yaml", "--robot", "xarm",
                             "--ip", host, "--seed", str(seed), "--no-multicast", "--connect",
                             f"tcp/127.0.0.1:{port}", "--time-limit", "120", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def on_cell(seed: int):
    port, host = free_port(), next_host()
    bus = Bus(loopback(listen=[port]))
    emulator = XArmEmulator(host, seed=seed).start()
    emulator.publish_vision(bus)
    return bus, emulator, host, port


def bench_sigint() -> list[tuple[str, str]]:
    """Row: from SIGINT to `bt-runtime run` to the arm at rest, against the brake from the peak speed."""
    bus, emulator, host, port = on_cell(0)
    try:
        run = run_tree(host, port, 0)
        wait_until(lambda: emulator.tcp_speed() > 0.05, 90, "motion")
        speed = emulator.tcp_speed()
        t0 = time.monotonic()
        run.send_signal(signal.SIGINT)
        run.communicate(timeout=30)
        wait_until(lambda: emulator.rest_time(t0) is not None, 5.0, "rest")
        rest = emulator.rest_time(t0) - t0
        peak = max(v for t, v in emulator.physics.speeds(t0) if t <= t0 + rest)
    finally:
        emulator.close()
        bus.close()
    return [(f"to rest after SIGINT to `bt-runtime run` (at {speed:.2f} m/s, peak {peak:.2f})",
             f"{ms(rest)}, of it the brake from the peak {ms(brake_time(peak))}; exit {run.returncode}")]


def bench_tasks(seeds: int) -> list[tuple[str, str]]:
    """Row: pick_and_place through the SDK for several seeds, judged by the simulation's ground truth."""
    ok, times = 0, []
    for seed in range(seeds):
        bus, emulator, host, port = on_cell(seed)
        try:
            run = run_tree(host, port, seed)
            _, err = run.communicate(timeout=240)
            with emulator.physics.lock:
                placed, why = Placed(emulator.cell, object="red_cube", target="tray").result()
            summary = next((line for line in err.splitlines() if line.startswith("pick_and_place:")), err[-200:])
            ok += run.returncode == 0 and placed
            times += [float(t) for t in re.findall(r"([0-9.]+) s runner time", summary)]
            print(f"   seed {seed}: exit {run.returncode}, placed {placed} {why} | {summary}", flush=True)
        finally:
            emulator.close()
            bus.close()
    return [(f"pick_and_place through the SDK, seeds 0 to {seeds - 1}, judged by the simulation",
             f"{ok} of {seeds}" + (f" ({min(times):.0f}-{max(times):.0f} s of runner time each)" if times else ""))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--skip-tasks", action="store_true")
    parser.add_argument("--out", help="write the table into this markdown file (docs/xarm.md, between its markers)")
    args = parser.parse_args()
    rows = bench_streaming() + bench_faults() + bench_sigint() + ([] if args.skip_tasks else bench_tasks(args.seeds))
    table = "\n".join(["| what | figure |", "| --- | --- |", *(f"| {what} | {figure} |" for what, figure in rows)])
    print(table)
    if args.out:
        write_block(Path(args.out), "<!-- xarm driver figures: bench/xarm_driver.py -->",
                    "<!-- end of the xarm driver figures -->", table, "python " + " ".join(sys.argv))


if __name__ == "__main__":
    main()
