"""A runner process for the tests: a small py_trees tree moving the remote robot, its status published.

`python bus_runner_proc.py LISTEN_PORT CONNECT_PORT...` (exit status: the runner's)."""

import sys
import time

import numpy as np
import py_trees
from py_trees.common import Status

from bt_runtime.core.blackboard import Blackboard
from bt_runtime.core.context import Context
from bt_runtime.observe.status import StatusPublisher
from bt_runtime.run.runner import Runner
from drivers.remote import make_remote


class MoveTo(py_trees.behaviour.Behaviour):
    def __init__(self, name, target, board):
        super().__init__(name)
        self.target, self.board, self.motion = np.array(target), board, None
        self.node_type = "MoveTo"

    def initialise(self):
        robot = self.context.service("robot")
        self.motion = robot.move_to(self.target, [1, 0, 0, 0], speed=0.3)

    def update(self):
        self.feedback_message = f"{self.motion.progress:.0%}"
        if self.motion.running:
            return Status.RUNNING
        if self.motion.status != "done":
            return Status.FAILURE
        self.board.set("/reached", self.name)
        return Status.SUCCESS


listen, connect = sys.argv[1], sys.argv[2:]
backend = make_remote({"listen": [f"tcp/127.0.0.1:{listen}"], "connect": [f"tcp/127.0.0.1:{p}" for p in connect],
                       "multicast": False})
board = Blackboard({"object": "red_cube"})
nodes = [MoveTo("approach", [0.35, 0.05, 0.25], board), MoveTo("place", [0.4, -0.05, 0.2], board)]
root = py_trees.composites.Sequence("deliver", memory=True, children=nodes)
tree = py_trees.trees.BehaviourTree(root)
tree.blackboard, tree.context = board, Context(clock=backend.clock, services=backend.services,
                                                       tick_hooks=backend.tick_hooks)
for node in nodes:
    node.context = tree.context
time.sleep(1.0)  # let the monitor's subscription reach this peer before the first snapshot
result = Runner(tree, rate=50, time_limit=20, observers=[StatusPublisher(backend.services["bus"], "deliver")]).run()
backend.close()
print(f"runner: {result.status.name} after {result.ticks} ticks", flush=True)
sys.exit(result.exit_code)
