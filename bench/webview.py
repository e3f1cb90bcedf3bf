"""Frame time of the web view (`bt-runtime view`) drawing a 300-node tree that changes at 50 Hz.

A real tree (a Repeat over 30 Fallback groups of a failing try and six 20 ms Waits, 302 nodes) is ticked
at 50 Hz on a stepped clock, so the running node walks through the tree and every tick changes a status
(and folds or unfolds a group every seven ticks); each snapshot goes to a ViewServer, and headless
Chromium shows the page. Baseline, in the same run: the same page with the same tree, not updated.
Rounds alternate (idle, 50 Hz, idle, 50 Hz, ...) so that load from other processes hits both alike.

Prints, per phase, the browser's frame interval (median, 95th percentile), the main thread's busy time
per second and per frame (Chromium's Performance.getMetrics TaskDuration), the snapshots the page drew,
and the ratios of 50 Hz to idle. A frame at 60 Hz lasts 16.7 ms: the view keeps up while its busy time
per frame stays well under that.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "bus"))
from bus_chromium import CHROMIUM, Page  # noqa: E402

from bt_runtime import load_tree  # noqa: E402
from bt_runtime.observe.status import StatusTracker  # noqa: E402
from bt_runtime.web import ViewServer  # noqa: E402

RATE_HZ = 50.0
PARTS = ("ScriptDuration", "RecalcStyleDuration", "LayoutDuration")  # of the main thread's busy time
FRAMES_JS = """window.__frames = []; (function loop(t) { window.__frames.push(t); requestAnimationFrame(loop); })
(performance.now()); 0"""  # installed once; measure() empties the list


def tree_yaml(groups: int = 30, waits: int = 6) -> str:
    check = "{CheckBlackboard: {key: flag, equals: false}}"
    wait = "{Wait: {seconds: 0.02}}"
    rows = [f"          - Fallback: {{name: group {g}, children: [{{Sequence: {{name: try {g}, children: [{check}]}}}},"
            f" {{Sequence: {{name: do {g}, children: [{', '.join([wait] * waits)}]}}}}]}}" for g in range(groups)]
    return ("version: 1\nname: bench\nblackboard: {flag: true}\nroot:\n  Repeat:\n    times: 1000000\n"
            "    child:\n      Sequence:\n        name: job\n        children:\n" + "\n".join(rows) + "\n")


class Ticker(threading.Thread):
    """Ticks the tree at RATE_HZ (wall time; the tree's clock steps 20 ms a tick) while `running` is set."""

    def __init__(self, tree, tracker: StatusTracker):
        super().__init__(daemon=True)
        self.tree, self.tracker = tree, tracker
        self.running = threading.Event()
        self.ticks = 0

    def run(self) -> None:
        next_at = time.monotonic()
        while True:
            self.running.wait()
            self.tree.tick()
            self.ticks += 1
            self.tracker.tick(self.tree, self.ticks, self.tree.context.clock.now())
            self.tree.context.clock.wait(1.0 / RATE_HZ)
            next_at = max(next_at + 1.0 / RATE_HZ, time.monotonic())
            time.sleep(max(0.0, next_at - time.monotonic()))


def measure(page: Page, seconds: float) -> dict:
    snaps = "trees.get('bench').history.length"
    before_metrics = _metrics(page)
    drawn_before = page.evaluate(snaps)
    page.evaluate("window.__frames = []")
    time.sleep(seconds)
    frames = page.evaluate("(() => { const f = window.__frames; window.__frames = []; return f; })()")
    after_metrics = _metrics(page)
    intervals = sorted(b - a for a, b in zip(frames, frames[1:], strict=False))
    per_s = {k: (after_metrics[k] - before_metrics[k]) * 1e3 / seconds for k in PARTS}
    busy_ms = (after_metrics["TaskDuration"] - before_metrics["TaskDuration"]) * 1e3
    return {**per_s, "median_ms": statistics.median(intervals), "p95_ms": intervals[int(0.95 * (len(intervals) - 1))],
            "busy_ms_per_s": busy_ms / seconds, "busy_ms_per_frame": busy_ms / max(1, len(intervals)),
            "snapshots": page.evaluate(snaps) - drawn_before}


def _metrics(page: Page) -> dict:
    return {m["name"]: m["value"] for m in page.call("Performance.getMetrics")["metrics"]}


def main(rounds: int = 3, seconds: float = 4.0) -> int:
    if CHROMIUM is None:
        print("chromium is not installed (Debian package: chromium)")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(tree_yaml())
        tree = load_tree(path)
    nodes = sum(1 for _ in tree.root.iterate())
    server = ViewServer(0).start()
    tracker = StatusTracker("bench", lambda payload: server.publish("status", payload))
    tracker.start(tree)
    ticker = Ticker(tree, tracker)
    ticker.start()
    results: dict[str, list[dict]] = {"idle": [], "50 Hz": []}
    try:
        with Page(server.url, size=(1400, 950)) as page:
            page.call("Performance.enable")
            page.wait_for("typeof trees !== 'undefined' && trees.has('bench')")
            page.evaluate(FRAMES_JS)
            for _ in range(rounds):
                for phase in results:
                    if phase == "idle":
                        ticker.running.clear()
                    else:
                        ticker.running.set()
                    time.sleep(0.3)
                    results[phase].append(measure(page, seconds))
            ticker.running.clear()
    finally:
        server.close()
    print(f"web view, {nodes}-node tree, {rounds} rounds of {seconds:.0f} s per phase, status snapshots at "
          f"{RATE_HZ:.0f} Hz in the 50 Hz phase ({ticker.ticks} ticks)")
    summary = {}
    for phase, runs in results.items():
        summary[phase] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        s = summary[phase]
        print(f"  {phase:>6}: frame interval {s['median_ms']:.1f} ms median, {s['p95_ms']:.1f} ms p95;"
              f" main thread busy {s['busy_ms_per_s']:.0f} ms/s, {s['busy_ms_per_frame']:.2f} ms/frame;"
              f" {s['snapshots'] / seconds:.0f} snapshots/s received\n"
              f"          of which script {s['ScriptDuration']:.0f}, style {s['RecalcStyleDuration']:.0f},"
              f" layout {s['LayoutDuration']:.0f} ms/s")
    idle, busy = summary["idle"], summary["50 Hz"]
    print(f"  ratio 50 Hz / idle: frame interval p95 x{busy['p95_ms'] / idle['p95_ms']:.2f},"
          f" busy time x{busy['busy_ms_per_s'] / max(idle['busy_ms_per_s'], 1e-6):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
