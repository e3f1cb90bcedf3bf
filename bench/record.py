"""What `bt-runtime run --record run.mcap` costs: `make demo`'s run (trees/prepare_mixture_hrc.yaml, seed 1,
in MuJoCo with the simulated person) as fast as it goes, or with `--realtime` paced as `make demo` is,
run bare and recorded, alternating (`--tree FILE --seed N` for another tree).

Prints the process CPU time (every thread) of the bare runs (the baseline) and of the recorded ones and
the difference as a share of the recorded run's CPU; the recorder's own CPU time (goal: under 10 % of the
run's), measured where it is spent: its observer calls on the tick thread (start/tick/stop), its listeners
(robot, person, camera) on the threads that call them, and its writer thread, that one per topic; the
longest a tick waited for the recorder, the ticks that overran their period (with `--realtime`: a delayed
tick), the file's size, and the load average while it ran.

`python bench/record.py --writers`: one minute of robot state at the runner's 50 Hz (six joints, the
gripper, the TCP as a transform) written by the `mcap` package as the recorder writes it, by the Foxglove
SDK (`foxglove-sdk`: MCAP, its FrameTransform channel and JSON channels) and by the Rerun SDK (`rerun-sdk`:
.rrd, Scalars and Transform3D), alternating rounds: process CPU (every thread) per minute of state, the
file's size and the import time. A library that is not installed is reported as such.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bt_runtime.cli.main import main as cli  # noqa: E402
from bt_runtime.observe import mcap_recorder  # noqa: E402

DEMO_TREE, DEMO_SEED = str(ROOT / "trees" / "prepare_mixture_hrc.yaml"), 1   # as the Makefile's demo
GOAL = 0.10


class TimedRecorder(mcap_recorder.McapRecorder):
    """The recorder, timing itself (thread CPU time, so that other threads' work is not counted): its
    observer calls and listeners on the threads that call them, and its writer thread per topic."""

    runs: list[dict] = []

    def __init__(self, path):
        self.cpu, self.worst, self.ticks, self.path = 0.0, 0.0, 0, path
        self.listeners, self.worst_listener, self.writer = 0.0, 0.0, 0.0
        self.topics: dict[str, list[float]] = {}   # topic -> [writer CPU s, messages]
        super().__init__(path)
        self._topic_of = {channel: topic for topic, channel in self._channels.items()}
        self._motions.accepted = self._listener(self._motions.accepted)
        TimedRecorder.runs.append(self.__dict__)

    def _timed(self, method, *args) -> float:
        """Run `method`, adding its CPU time; its wall time."""
        t0, w0 = time.thread_time(), time.perf_counter()
        method(*args)
        self.cpu += time.thread_time() - t0
        return time.perf_counter() - w0

    def _listener(self, fn):
        def timed(*args):
            t0, w0 = time.thread_time(), time.perf_counter()
            fn(*args)
            self.listeners += time.thread_time() - t0
            self.worst_listener = max(self.worst_listener, time.perf_counter() - w0)
        return timed

    def start(self, tree, context):
        self._timed(super().start, tree, context)

    def tick(self, tree, tick_count, now):
        self.ticks += 1
        self.runtime = now
        self.worst = max(self.worst, self._timed(super().tick, tree, tick_count, now))

    def stop(self, tree, status):
        self._timed(super().stop, tree, status)

    def _record_hri(self, request):
        self._listener(super()._record_hri)(request)

    def _record_vision(self, vision, snapshot):
        self._listener(super()._record_vision)(vision, snapshot)

    def _write(self):
        t0 = time.thread_time()
        super()._write()
        self.writer = time.thread_time() - t0

    def _write_message(self, channel, log_ns, encode, args):
        t0 = time.thread_time()
        super()._write_message(channel, log_ns, encode, args)
        cost = self.topics.setdefault(self._topic_of[channel], [0.0, 0])
        cost[0] += time.thread_time() - t0
        cost[1] += 1


def run(tree: str, args: list[str]) -> tuple[float, float, int]:
    """Process and main (tick) thread CPU seconds of one `bt-runtime run`, and the ticks that overran."""
    t0, m0 = time.process_time(), time.thread_time()
    with contextlib.redirect_stderr(io.StringIO()) as err:
        code = cli(["run", tree, *args])
    if code != 0:
        raise SystemExit(f"bt-runtime run {tree} {' '.join(args)} failed ({code}):\n{err.getvalue()[-2000:]}")
    overruns = re.search(r"(\d+) overruns", err.getvalue())
    return time.process_time() - t0, time.thread_time() - m0, int(overruns.group(1)) if overruns else 0


def _spread(values) -> str:
    return f"{statistics.median(values):.2f} s ({min(values):.2f} to {max(values):.2f})"


def main(tree: str, seed: int, rounds: int, realtime: bool) -> int:
    mcap_recorder.McapRecorder = TimedRecorder  # cli imports it when --record is given
    common = ["--seed", str(seed), *(["--realtime"] if realtime else [])]
    bare, recorded = [], []
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        if not realtime:
            run(tree, common)  # warm-up: imports, the skills' caches
        for k in range(rounds):
            bare.append(run(tree, common))
            recorded.append(run(tree, [*common, "--record", str(Path(tmp) / f"run{k}.mcap")]))
            load.append(os.getloadavg()[0])
        sizes = [Path(r["path"]).stat().st_size for r in TimedRecorder.runs]
    runs = TimedRecorder.runs
    minutes = statistics.median(r["runtime"] for r in runs) / 60.0
    med = statistics.median
    own_tick, listeners, writer = med(r["cpu"] for r in runs), med(r["listeners"] for r in runs), med(r["writer"] for r in runs)
    own = med(r["cpu"] + r["listeners"] + r["writer"] for r in runs)
    cpu_bare, cpu_rec = med(c for c, _, _ in bare), med(c for c, _, _ in recorded)
    share = (cpu_rec - cpu_bare) / cpu_rec
    ticks = runs[0]["ticks"]
    print(f"{Path(tree).name} seed {seed} in MuJoCo {'paced to wall time' if realtime else 'as fast as it goes'}, "
          f"{rounds} bare and {rounds} recorded runs alternating, {minutes * 60:.1f} s of runner time and {ticks} "
          f"ticks each (medians); load average {min(load):.1f} to {max(load):.1f} (2 cores)")
    pairs = [(r - b) / r for (b, _, _), (r, _, _) in zip(bare, recorded, strict=True)]
    print(f"  process CPU per run: bare {_spread([c for c, _, _ in bare])}, recorded {_spread([c for c, _, _ in recorded])}:"
          f" the difference of the medians is {share:.1%} of the recorded run's CPU; of each recorded run and the bare"
          f" one before it {', '.join(f'{d:.1%}' for d in pairs)} (median {statistics.median(pairs):.1%})")
    print(f"  the recorder's own CPU: {own:.2f} s, {own / cpu_rec:.1%} of the recorded run's (goal < {GOAL:.0%}), "
          f"{own / minutes:.2f} s per minute of run:")
    print(f"    observer calls on the tick thread {own_tick * 1e3:.0f} ms ({own_tick / ticks * 1e6:.0f} us a tick), "
          f"listeners (robot, person, camera) {listeners * 1e3:.0f} ms, writer thread {writer * 1e3:.0f} ms")
    print(f"  the longest a tick waited for the recorder: {max(r['worst'] for r in runs) * 1e3:.2f} ms in its "
          f"observer calls, {max(r['worst_listener'] for r in runs) * 1e3:.2f} ms in a listener (wall time)")
    print("  the writer thread per topic (encoding and writing; median run):")
    for topic in sorted(runs[0]["topics"], key=lambda t: -runs[0]["topics"][t][0]):
        cpu, count = med(r["topics"].get(topic, [0.0, 0])[0] for r in runs), runs[0]["topics"][topic][1]
        print(f"    {topic}: {cpu * 1e3:.0f} ms, {count} messages, {cpu / count * 1e6:.0f} us each")
    print(f"  ticks overrunning their period: bare {[o for _, _, o in bare]}, recorded {[o for _, _, o in recorded]}")
    print(f"  file: {med(sizes) / 1e3:.0f} kB, {med(sizes) / minutes / 1e6:.2f} MB per minute of run")
    return 0 if own / cpu_rec < GOAL else 1


STATE_HZ = 50.0


def state_minute():
    """One minute of a plausible arm state at STATE_HZ: (t, joints, gripper, position, xyzw quaternion)."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    t = np.arange(0.0, 60.0, 1.0 / STATE_HZ)
    joints = 0.5 * np.sin(np.outer(t, np.linspace(0.2, 0.7, 6)))
    position = np.stack([0.4 + 0.1 * np.sin(0.5 * t), 0.1 * np.cos(0.5 * t), 0.25 + 0.05 * np.sin(t)], axis=1)
    quaternion = Rotation.from_euler("xz", np.stack([np.full_like(t, np.pi), 0.3 * np.sin(t)], axis=1)).as_quat()
    gripper = 425 + 425 * np.cos(0.2 * t)
    return [(float(t[k]), joints[k].tolist(), float(gripper[k]), position[k].tolist(), quaternion[k].tolist())
            for k in range(len(t))]


def write_mcap(path, samples) -> None:
    """As McapRecorder writes the state: JSON with JSON Schemas, via its own writer thread."""
    recorder = mcap_recorder.McapRecorder(path)
    t0 = time.time_ns()
    for t, joints, gripper, position, quaternion in samples:
        recorder._log_ns = t0 + int(t * 1e9)
        recorder.defer("/robot/joints", mcap_recorder._joints, t, joints)
        recorder.defer("/robot/gripper", mcap_recorder._gripper, t, gripper)
        recorder.defer("/tf", mcap_recorder._transform, "tcp", position, quaternion)
    recorder.close()


def write_foxglove(path, samples) -> None:
    import foxglove
    from foxglove.channels import FrameTransformChannel
    from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3

    writer = foxglove.open_mcap(str(path), allow_overwrite=True)
    joints_channel = foxglove.Channel("/robot/joints", schema=mcap_recorder.TOPICS["/robot/joints"][1])
    gripper_channel = foxglove.Channel("/robot/gripper", schema=mcap_recorder.TOPICS["/robot/gripper"][1])
    tf = FrameTransformChannel("/tf")
    t0 = time.time_ns()
    for t, joints, gripper, position, quaternion in samples:
        ns = t0 + int(t * 1e9)
        joints_channel.log({"time": t, "name": mcap_recorder.JOINTS, "position": joints}, log_time=ns)
        gripper_channel.log({"time": t, "position": gripper}, log_time=ns)
        tf.log(FrameTransform(timestamp=Timestamp(ns // 10**9, ns % 10**9), parent_frame_id="base",
                              child_frame_id="tcp", translation=Vector3(x=position[0], y=position[1], z=position[2]),
                              rotation=Quaternion(x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3])),
               log_time=ns)
    writer.close()


def write_rerun(path, samples) -> None:
    import rerun as rr

    rec = rr.RecordingStream("bt-runtime-bench")
    rec.save(str(path))
    t0 = time.time()
    for t, joints, gripper, position, quaternion in samples:
        rec.set_time("time", timestamp=t0 + t)
        rec.log("robot/joints", rr.Scalars(joints))
        rec.log("robot/gripper", rr.Scalars([gripper]))
        rec.log("robot/tcp", rr.Transform3D(translation=position, quaternion=rr.Quaternion(xyzw=quaternion)))
    rec.flush()
    rec.disconnect()


WRITERS = {"mcap (the recorder)": ("mcap.writer", write_mcap, ".mcap"), "Foxglove SDK": ("foxglove", write_foxglove, ".mcap"),
           "Rerun SDK": ("rerun", write_rerun, ".rrd")}


def import_seconds(module: str) -> float | None:
    """Wall time of `import module` in a fresh interpreter (None when it is not installed)."""
    import subprocess

    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return float(done.stdout) if done.returncode == 0 else None


def compare_writers(rounds: int = 3) -> int:
    samples = state_minute()
    cpu: dict[str, list[float]] = {name: [] for name in WRITERS}
    sizes: dict[str, int] = {}
    present = {name: import_seconds(module) for name, (module, _, _) in WRITERS.items()}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds + 1):    # round 0 warms up (imports, first allocations)
            for name, (_, write, suffix) in WRITERS.items():
                if present[name] is None:
                    continue
                path = Path(tmp) / f"{name.split()[0]}{k}{suffix}"
                t0 = time.process_time()
                write(path, samples)
                if k:
                    cpu[name].append(time.process_time() - t0)
                    sizes[name] = path.stat().st_size
    print(f"one minute of robot state at {STATE_HZ:g} Hz ({len(samples)} samples: joints, gripper, TCP transform), "
          f"{rounds} rounds alternating, medians")
    for name, (module, _, _) in WRITERS.items():
        if present[name] is None:
            print(f"  {name}: not installed (import {module} failed)")
            continue
        print(f"  {name}: {statistics.median(cpu[name]) * 1e3:.0f} ms CPU per minute of state, "
              f"{sizes[name] / 1e3:.0f} kB, import {present[name] * 1e3:.0f} ms")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--writers", action="store_true", help="compare the writers on one minute of state")
    parser.add_argument("--tree", default=DEMO_TREE)
    parser.add_argument("--seed", type=int, default=DEMO_SEED)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--realtime", action="store_true", help="paced to wall time, as `make demo` runs")
    options = parser.parse_args()
    sys.exit(compare_writers() if options.writers else
             main(options.tree, options.seed, options.rounds, options.realtime))
