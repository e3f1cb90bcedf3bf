"""Extra tick latency of `bt-runtime run --groot2`: a 100-node tree ticked bare against the same tree
ticked with the Groot2 publisher, while a Groot2 stand-in in another process polls the status over
ZeroMQ every 20 ms (Groot2's monitor polls about as often) and the full tree and blackboard once.

Prints the median microseconds per tick of both (alternating rounds, so that load from other processes
hits both alike), the extra microseconds per tick and the ratio, and the publisher's own per-tick
status copy. Goal: under 50 us extra per tick.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "interop"))
from groot2_client import free_port_pair  # noqa: E402

from bt_runtime import load_tree  # noqa: E402
from bt_runtime.interop.groot2 import Groot2Publisher  # noqa: E402

GOAL_US = 50.0
POLLER = """
import sys, time
sys.path.insert(0, {client_dir!r})
from groot2_client import Client
client = Client({port})
client.full_tree(); client.blackboard("bench")
while True:
    client.status()
    time.sleep(0.02)
"""


def tree_yaml(groups: int = 9, leaves: int = 10) -> str:
    """A reactive root over `groups` Sequences of `leaves` conditions, the last leaf Running: 100 nodes
    ticked every tick, and the tree never finishes."""
    check = "{CheckBlackboard: {key: flag, equals: true}}"
    rows = [f"      - Sequence: {{name: g{g}, children: [{', '.join([check] * leaves)}]}}" for g in range(groups - 1)]
    rows.append(f"      - Sequence: {{name: last, children: [{', '.join([check] * (leaves - 1))}, Running]}}")
    return ("version: 1\nname: bench\nblackboard: {flag: true}\nroot:\n  Sequence:\n    memory: false\n"
            "    children:\n" + "\n".join(rows) + "\n")


def per_tick_us(tree, observer, seconds: float) -> float:
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        tree.tick()
        if observer:
            observer.tick(tree, n, 0.0)
        n += 1
    return (time.perf_counter() - t0) / n * 1e6


def main(rounds: int = 11, seconds: float = 0.3) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(tree_yaml())
        bare, watched = load_tree(path), load_tree(path)
    nodes = sum(1 for _ in watched.root.iterate())
    port = free_port_pair()
    publisher = Groot2Publisher(watched, port, host="127.0.0.1")
    publisher.start(watched, watched.context)
    poller = subprocess.Popen([sys.executable, "-c", POLLER.format(client_dir=str(ROOT / "tests" / "interop"),
                                                                   port=port)])
    try:
        time.sleep(1.0)  # the poller connected and polling
        samples: dict[str, list[float]] = {"bare": [], "groot2": []}
        for _ in range(rounds):
            samples["bare"].append(per_tick_us(bare, None, seconds))
            samples["groot2"].append(per_tick_us(watched, publisher, seconds))
        copy = sorted(_copy_us(publisher, watched) for _ in range(rounds))[rounds // 2]
    finally:
        poller.kill()
        poller.wait()
        publisher.close()
    base, with_groot2 = (sorted(v)[len(v) // 2] for v in samples.values())
    extra = sorted(g - b for b, g in zip(samples["bare"], samples["groot2"], strict=True))[rounds // 2]
    print(f"{nodes}-node tree, median of {rounds} alternating rounds of {seconds} s, Groot2 stand-in polling "
          "STATUS every 20 ms")
    print(f"  tick without --groot2: {base:8.1f} us")
    print(f"  tick with    --groot2: {with_groot2:8.1f} us   (ratio {with_groot2 / base:.3f})")
    print(f"  extra per tick:        {extra:8.1f} us   (median of the rounds' differences; the publisher's status copy alone: {copy:.1f} us)")
    print(f"  goal: under {GOAL_US:.0f} us extra per tick: {'met' if extra < GOAL_US else 'NOT met'}")
    return 0


def _copy_us(publisher, tree, n: int = 2000) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        publisher.tick(tree, 0, 0.0)
    return (time.perf_counter() - t0) / n * 1e6


if __name__ == "__main__":
    sys.exit(main())
