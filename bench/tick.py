"""Tick cost of trees built by `load_tree` against the same trees built by hand with py_trees.

Trees: a reactive root Sequence over groups of 10 leaves (each group a Sequence with memory), with
constant leaves (Success) or blackboard-condition leaves (our CheckBlackboard against py_trees'
CheckBlackboardVariableValue on its own blackboard). Prints microseconds per node for both and the
ratio, without and with the flight recorder (on our tree only; the baseline stays plain py_trees), and
the time to load a 1000-node file.
Goals: ratio <= 1.10 without the recorder, <= 1.30 with it; loading 1000 nodes within 200 ms.
"""

from __future__ import annotations

import operator
import os
import sys
import tempfile
import time
from pathlib import Path

import py_trees
from py_trees.common import ComparisonExpression

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bt_runtime import load_tree  # noqa: E402
from bt_runtime.observe.recorder import FlightRecorder  # noqa: E402

GROUP = 10


def yaml_tree(leaves: int, kind: str) -> str:
    leaf = "Success" if kind == "constant" else "{CheckBlackboard: {key: flag, equals: true}}"
    groups = "\n".join(
        f"      - Sequence: {{name: g{g}, children: [{', '.join([leaf] * GROUP)}]}}" for g in range(leaves // GROUP))
    return f"version: 1\nblackboard: {{flag: true}}\nroot:\n  Sequence:\n    memory: false\n    children:\n{groups}\n"


def hand_tree(leaves: int, kind: str) -> py_trees.trees.BehaviourTree:
    py_trees.blackboard.Blackboard.clear()
    writer = py_trees.blackboard.Client(name="bench")
    writer.register_key("flag", access=py_trees.common.Access.WRITE)
    writer.flag = True

    def leaf():
        if kind == "constant":
            return py_trees.behaviours.Success("Success")
        return py_trees.behaviours.CheckBlackboardVariableValue(
            "CheckBlackboard", ComparisonExpression("flag", True, operator.eq))

    groups = [py_trees.composites.Sequence(f"g{g}", memory=True, children=[leaf() for _ in range(GROUP)])
              for g in range(leaves // GROUP)]
    return py_trees.trees.BehaviourTree(py_trees.composites.Sequence("Sequence", memory=False, children=groups))


def compare(ours, hand, nodes: int, recorder: FlightRecorder | None, rounds: int = 9,
            seconds: float = 0.15) -> tuple[float, float]:
    """Median microseconds per node per tick of both trees, measured in alternating rounds so that load
    from other processes hits both alike. The recorder, when given, observes our tree only: the
    baseline is plain py_trees."""
    if recorder:
        recorder.start(ours, ours.context)
    samples: dict[str, list[float]] = {"ours": [], "hand": []}
    for _ in range(rounds):
        for label, tree, rec in (("ours", ours, recorder), ("hand", hand, None)):
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                tree.tick()
                if rec:
                    rec.tick(tree, n, 0.0)
                n += 1
            samples[label].append((time.perf_counter() - t0) / n / nodes * 1e6)
    if recorder:
        recorder.stop(ours, ours.root.status)
    return tuple(sorted(v)[len(v) // 2] for v in samples.values())


def context_for(tree):
    from bt_runtime import Blackboard, Context

    tree.context = Context()
    tree.blackboard = Blackboard()
    return tree


def main() -> None:
    tmp = Path(tempfile.mkdtemp())
    print(f"{'tree':<22}{'recorder':<10}{'load_tree us/node':>18}{'by hand us/node':>17}{'ratio':>8}")
    for leaves in (100, 1000):
        for kind in ("constant", "blackboard"):
            path = tmp / f"t{leaves}{kind}.yaml"
            path.write_text(yaml_tree(leaves, kind))
            nodes = leaves + leaves // GROUP + 1
            for with_recorder in (False, True):
                ours = load_tree(path)
                hand = context_for(hand_tree(leaves, kind))
                recorder = FlightRecorder(open(os.devnull, "w")) if with_recorder else None  # noqa: SIM115
                a, b = compare(ours, hand, nodes, recorder)
                print(f"{f'{leaves} {kind}':<22}{'on' if with_recorder else 'off':<10}{a:>18.3f}{b:>17.3f}{a / b:>8.2f}")
    path = tmp / "load1000.yaml"
    path.write_text(yaml_tree(1000, "blackboard"))
    load_tree(path)  # warm imports and plugin discovery
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        load_tree(path)
        times.append(time.perf_counter() - t0)
    print(f"load_tree of a {1000 + 100 + 1}-node file: {sorted(times)[2] * 1e3:.1f} ms (goal 200 ms)")


if __name__ == "__main__":
    main()
