"""What `bt-runtime run --record run.mcap` costs: trees/pick_and_place.yaml in MuJoCo (as fast as it goes),
run bare and recorded, alternating.

Prints the process CPU time of a bare run (the baseline) and of a recorded one, the recorder's own CPU
time (measured inside its start/tick/stop) as a share of the recorded run's, the longest a tick waited
for the recorder, and the file's size, all also per minute of runner time. Goal: under 10 % of the
run's CPU.

`python bench/record.py --writers`: one minute of robot state at the runner's 50 Hz (six joints, the
gripper, the TCP as a transform) written by the `mcap` package as the recorder writes it, by the Foxglove
SDK (`foxglove-sdk`: MCAP, its FrameTransform channel and JSON channels) and by the Rerun SDK (`rerun-sdk`:
.rrd, Scalars and Transform3D), alternating rounds: process CPU (every thread) per minute of state, the
file's size and the import time. A library that is not installed is reported as such.
"""

from __future__ import annotations

import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bt_runtime import mcap_recorder  # noqa: E402
from bt_runtime.cli import main as cli  # noqa: E402

TREE = str(ROOT / "trees" / "pick_and_place.yaml")
GOAL = 0.10


class TimedRecorder(mcap_recorder.McapRecorder):
    """The recorder, timing itself (thread CPU time, so that other threads' work is not counted)."""

    runs: list[dict] = []

    def __init__(self, path):
        super().__init__(path)
        self.cpu, self.worst, self.ticks, self.path = 0.0, 0.0, 0, path
        TimedRecorder.runs.append(self.__dict__)

    def _timed(self, method, *args):
        t0, w0 = time.thread_time(), time.perf_counter()
        method(*args)
        self.cpu += time.thread_time() - t0
        self.worst = max(self.worst, time.perf_counter() - w0)

    def start(self, tree, context):
        self._timed(super().start, tree, context)

    def tick(self, tree, tick_count, now):
        self.ticks += 1
        self.runtime = now
        self._timed(super().tick, tree, tick_count, now)

    def stop(self, tree, status):
        self._timed(super().stop, tree, status)


def run(args: list[str]) -> float:
    """Process CPU seconds of one `bt-runtime run`."""
    t0 = time.process_time()
    with contextlib.redirect_stderr(io.StringIO()):
        code = cli(["run", TREE, *args])
    if code != 0:
        raise SystemExit(f"bt-runtime run {TREE} {' '.join(args)} failed ({code})")
    return time.process_time() - t0


def main(rounds: int = 3) -> int:
    mcap_recorder.McapRecorder = TimedRecorder  # cli imports it when --record is given
    bare, recorded = [], []
    with tempfile.TemporaryDirectory() as tmp:
        run([])  # warm-up: imports, the skills' caches
        for k in range(rounds):
            bare.append(run([]))
            recorded.append(run(["--record", str(Path(tmp) / f"run{k}.mcap")]))
        sizes = [Path(r["path"]).stat().st_size for r in TimedRecorder.runs]
    runs = TimedRecorder.runs
    minutes = statistics.median(r["runtime"] for r in runs) / 60.0
    own = statistics.median(r["cpu"] for r in runs)
    cpu_bare, cpu_rec = statistics.median(bare), statistics.median(recorded)
    print(f"{Path(TREE).name} in MuJoCo, {rounds} bare and {rounds} recorded runs, "
          f"{minutes * 60:.1f} s of runner time and {runs[0]['ticks']} ticks each (medians)")
    print(f"  CPU per run: bare {cpu_bare:.2f} s, recorded {cpu_rec:.2f} s (x{cpu_rec / cpu_bare:.3f})")
    print(f"  the recorder itself: {own * 1e3:.0f} ms CPU = {own / cpu_rec:.1%} of the recorded run's CPU"
          f" (goal < {GOAL:.0%}); {own / minutes:.2f} s CPU per minute of run;"
          f" {own / runs[0]['ticks'] * 1e6:.0f} us per tick, longest {max(r['worst'] for r in runs) * 1e3:.2f} ms")
    print(f"  file: {statistics.median(sizes) / 1e3:.0f} kB, {statistics.median(sizes) / minutes / 1e6:.2f} MB"
          " per minute of run")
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
        recorder.put("/robot/joints", {"time": t, "name": mcap_recorder.JOINTS, "position": joints})
        recorder.put("/robot/gripper", {"time": t, "position": gripper})
        recorder._transform("tcp", position, quaternion)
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
    sys.exit(compare_writers() if "--writers" in sys.argv[1:] else main())
