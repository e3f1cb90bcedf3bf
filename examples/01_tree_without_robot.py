"""Lesson 1: load a tree file and tick it to the end, with no robot and no simulator.

`load_tree` reads and checks the YAML (an invalid file raises TreeError naming FILE:LINE:COLUMN), builds
the py_trees tree and binds it to a Context (a clock and the services nodes use; here none). The Runner
ticks it at `rate` Hz of that clock: a SteppedClock advances by one period per tick, so a `Wait` of 0.2 s
costs no wall time. Run it: `python examples/01_tree_without_robot.py`.
"""

from pathlib import Path

from bt_runtime import Context, Runner, SteppedClock, load_tree

TREE = Path(__file__).resolve().parents[1] / "trees" / "examples" / "core_demo.yaml"

tree = load_tree(TREE, context=Context(clock=SteppedClock()))
result = Runner(tree, rate=50).run()
print(f"{tree.name}: {result.status.name} after {result.ticks} ticks, {result.time:.2f} s of tree time")
print("the last order handled:", tree.blackboard.get("/last_done"))  # keys are absolute: /name
raise SystemExit(result.exit_code)
