"""What `bt-runtime run --record run.mcap` costs: trees/pick_and_place.yaml in MuJoCo (as fast as it goes),
run bare and recorded, alternating.

Prints the process CPU time of a bare run (the baseline) and of a recorded one, the recorder's own CPU
time (measured inside its start/tick/stop) as a share of the recorded run's, the longest a tick waited
for the recorder, and the file's size, all also per minute of runner time. Goal: under 10 % of the
run's CPU.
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


if __name__ == "__main__":
    sys.exit(main())
