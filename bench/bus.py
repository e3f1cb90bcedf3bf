"""Bus benchmark: state-message latency at 250 Hz on loopback through bt_runtime.bus against raw zenoh
put/subscribe, in the same run; and the encoding time of a 100-node tree status snapshot.

A child process publishes; this process subscribes. Rounds alternate raw and bus so that both see the same
machine load. Latency is receive time minus the send time carried in the message (CLOCK_MONOTONIC is
shared by processes). Goals: bus p99 within 1 ms and at most 20% over raw; a snapshot within 200 us.

    python bench/bus.py [--seconds 3] [--rounds 4]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import py_trees
import zenoh

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig
from bt_runtime.core.blackboard import Blackboard
from bt_runtime.observe.status import StatusTracker, describe

RATE_HZ = 250.0


def _config(listen=(), connect=()) -> BusConfig:
    return BusConfig(listen=list(listen), connect=list(connect), multicast=False)


def _state(i: int) -> dict:
    state = SimpleNamespace(time=i / RATE_HZ, joints=np.linspace(-1, 1, 6) + i * 1e-4,
                            position=np.array([0.3, 0.0, 0.2]), orientation=np.array([1.0, 0, 0, 0]),
                            gripper=850.0, moving=True, error=None, error_code=0)
    return messages.state_message(state, {"7": {"status": "running", "progress": 0.5, "error": None,
                                                "duration": 2.0}})


def publish(endpoint: str, mode: str, seconds: float) -> None:
    """Child: publish state messages at RATE_HZ for `seconds`, stamped with the send time."""
    period = 1.0 / RATE_HZ
    config = _config(connect=[endpoint])
    if mode == "raw":
        session = zenoh.open(config.zenoh_config())
        send, close = (lambda msg: session.put(key, json.dumps(msg, separators=(",", ":")).encode())), session.close
    else:
        bus = Bus(config)
        send, close = (lambda msg: bus.put(key, msg)), bus.close
    key = config.keys.state
    time.sleep(1.0)  # routes settle
    deadline = time.monotonic()
    for i in range(int(seconds * RATE_HZ)):
        msg = _state(i)
        msg["sent_ns"] = time.monotonic_ns()
        send(msg)
        deadline += period
        time.sleep(max(0.0, deadline - time.monotonic()))
    time.sleep(0.2)
    close()


def latency_round(mode: str, seconds: float) -> np.ndarray:
    """Latencies (us) of one round: this process listens, a child publishes."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    config = _config(listen=[endpoint])
    got: list[int] = []
    if mode == "raw":
        session = zenoh.open(config.zenoh_config())

        def raw(sample):
            msg = json.loads(sample.payload.to_bytes())
            got.append(time.monotonic_ns() - msg["sent_ns"])
        sub = session.declare_subscriber(config.keys.state, raw)
    else:
        bus = Bus(config)
        bus.subscribe(bus.keys.state, lambda msg: got.append(time.monotonic_ns() - msg["sent_ns"]), kind="state")
    subprocess.run([sys.executable, __file__, "--child", endpoint, mode, str(seconds)], check=True)
    if mode == "raw":
        sub.undeclare()
        session.close()
    else:
        bus.close()
    expected = int(seconds * RATE_HZ)
    if len(got) < 0.95 * expected:
        raise SystemExit(f"{mode}: received {len(got)} of {expected} messages")
    return np.array(got) / 1e3


def build_tree(n: int) -> py_trees.trees.BehaviourTree:
    """`n` nodes (1 + a multiple of 11): a parallel root over sequences of ten leaves, a small blackboard."""
    groups = []
    for g in range((n - 1) // 11):
        leaves = [py_trees.behaviours.Running(f"leaf_{g}_{k}") for k in range(10)]
        groups.append(py_trees.composites.Sequence(f"group_{g}", memory=True, children=leaves))
    root = py_trees.composites.Parallel("root", policy=py_trees.common.ParallelPolicy.SuccessOnAll(),
                                        children=groups)
    tree = py_trees.trees.BehaviourTree(root)
    tree.blackboard = Blackboard({"object": "red_cube", "pose": [0.4, 0.1, 0.05, 0, 0, 0, 1], "count": 3})
    return tree


def snapshot_timing(n_nodes: int = 100, repeats: int = 3000) -> tuple[float, float, int]:
    """Median us per snapshot: StatusTracker, and the naive baseline (json.dumps of the whole dict)."""
    tree = build_tree(n_nodes)
    tracker = StatusTracker("bench", emit=lambda payload: None)
    tracker.start(tree)
    tree.tick()
    tracker.tick(tree, 1, 0.02)
    nodes, table = describe(tree.root)

    def naive() -> bytes:
        return json.dumps({"v": 1, "kind": "status", "tree": "bench", "seq": 1, "tick": 1, "time": 0.02,
                           "root": nodes[0].status.value, "done": False,
                           "nodes": [{**row, "status": n.status.value, "feedback": n.feedback_message}
                                     for row, n in zip(table, nodes, strict=True)],
                           "blackboard": dict(tree.blackboard.items()), "stats": tracker.stats.as_dict()}).encode()

    def per_call(fn) -> float:
        samples = []
        for _ in range(7):
            t = time.perf_counter()
            for _ in range(repeats // 7):
                fn()
            samples.append((time.perf_counter() - t) / (repeats // 7) * 1e6)
        return float(np.median(samples))
    messages.decode(tracker.snapshot(1, 0.02), "status")  # what is timed is a valid message
    return per_call(lambda: tracker.snapshot(1, 0.02)), per_call(naive), len(nodes)


def codec_timing(repeats: int = 20000) -> tuple[float, float]:
    """us per state message, encode then decode: the bus module (with validation) and plain json."""
    msg = {**_state(3), "sent_ns": 1}

    def ours():
        messages.read(messages.encode(msg), "bench", "state")

    def plain():
        json.loads(json.dumps(msg, separators=(",", ":")).encode())
    out = []
    for fn in (ours, plain):
        t = time.perf_counter()
        for _ in range(repeats):
            fn()
        out.append((time.perf_counter() - t) / repeats * 1e6)
    return out[0], out[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per round (default 3)")
    parser.add_argument("--rounds", type=int, default=4, help="rounds per path, alternating (default 4)")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        publish(args.child[0], args.child[1], float(args.child[2]))
        return
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    samples = {"raw": [], "bus": []}
    for _ in range(args.rounds):
        for mode in ("raw", "bus"):
            samples[mode].append(latency_round(mode, args.seconds))
    print(f"state messages at {RATE_HZ:g} Hz on loopback, {args.rounds} x {args.seconds:g} s per path")
    stats = {}
    for mode, parts in samples.items():
        lat = np.concatenate(parts)
        stats[mode] = (np.percentile(lat, 50), np.percentile(lat, 99))
        print(f"  {mode:4s} n={lat.size:5d}  p50 {stats[mode][0]:7.1f} us  p99 {stats[mode][1]:7.1f} us  "
              f"max {lat.max():8.1f} us")
    p50_ratio, p99_ratio = (stats["bus"][i] / stats["raw"][i] for i in (0, 1))
    print(f"  bus / raw: p50 x{p50_ratio:.2f}, p99 x{p99_ratio:.2f}  "
          f"(goal: p99 <= 1000 us: {'met' if stats['bus'][1] <= 1000 else 'MISSED'}; "
          f"<= x1.20: {'met' if p99_ratio <= 1.2 else 'MISSED'})")
    ours, plain = codec_timing()
    print(f"  CPU per message, encode + decode: bus {ours:.1f} us (validated), plain json {plain:.1f} us")
    fast, naive, n = snapshot_timing()
    print(f"snapshot of a {n}-node tree: {fast:.1f} us (naive json.dumps of the whole snapshot: {naive:.1f} us, "
          f"x{naive / fast:.1f}); goal <= 200 us: {'met' if fast <= 200 else 'MISSED'}")


if __name__ == "__main__":
    main()
