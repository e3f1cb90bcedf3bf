"""Lesson 3: the same kind of tree on a (simulated) arm: a backend gives the runner a clock and services.

`make_backend("sim", options)` builds the MuJoCo cell (the xArm6, the table, tagged objects placed by
`seed`) with service "robot" (a SimRobot, the `drivers.robot.Robot` interface the real driver also
implements) and a SteppedClock that steps the physics by each tick's period; the service providers then
add "vision" (the simulated wrist camera through ArUco detection) and the others. The robot nodes
(`MoveTo`, `GripperOpen`, `GripperClose`) are RUNNING while the arm moves; `LocateObject` writes the
red cube's pose, as the camera sees it, to the blackboard. `bt-runtime run examples/03_tree_in_mujoco.yaml`
does the same from the command line. Run it: `python examples/03_tree_in_mujoco.py`.
"""

from pathlib import Path

import numpy as np

from bt_runtime import Context, Runner, load_tree
from bt_runtime.core.backend import make_backend

backend = make_backend("sim", {"seed": 0})
try:
    context = Context(clock=backend.clock, services=backend.services, seed=0)
    tree = load_tree(Path(__file__).with_suffix(".yaml"), context=context)
    result = Runner(tree, rate=50, time_limit=30).run()
    red = tree.blackboard.get("/red", None)
    truth = backend.services["sim"].object_pose("red_cube")[0]
    tcp = backend.services["robot"].state().position
finally:
    backend.close()
print(f"{tree.name}: {result.status.name} after {result.ticks} ticks, {result.time:.1f} s of simulated time")
if red is not None:
    seen = np.asarray(red["position"])
    print(f"red cube seen at {np.round(seen, 3)} m, truth {np.round(truth, 3)} m: "
          f"{1000 * np.linalg.norm(seen - truth):.1f} mm apart; the TCP is {1000 * (tcp[2] - seen[2]):.0f} mm above it")
raise SystemExit(result.exit_code)
