"""Lesson 2: write a node type, register it, and use it in a tree.

A node type is a class (`Leaf` for actions and conditions) registered with the parameters a tree gives
it: `register_node` is what validation, the JSON Schema and `bt-runtime nodes` read, so a misspelt or
missing parameter is a located error before anything runs. The lifecycle is py_trees':

- `initialise()`: each time the node starts (after SUCCESS/FAILURE or a halt); read the inputs here.
- `update()`: every tick while RUNNING; never block (a long job returns RUNNING and is polled).
- `terminate(new_status)`: INVALID means halted from outside: stop whatever the node started.

`self.p(name)` reads a parameter (a `"{key}"` value is read from the blackboard); `self.write(name, value)`
writes an output port; `raise NodeFailure(message)` ends the node in FAILURE with that message as feedback.
The tree that uses it is `02_custom_node.yaml`. Run it: `python examples/02_custom_node.py`.
"""

from pathlib import Path

from py_trees.common import Status

from bt_runtime import Context, Leaf, NodeFailure, Param, Runner, SteppedClock, load_tree, register_node


@register_node("CountDown", kind="action", doc="Running for `ticks` ticks, then writes `done_at` (runner time).",
               params=[Param("ticks", "integer", required=True, minimum=1, doc="how many ticks to run"),
                       Param("limit", "integer", default=10, minimum=1, doc="more ticks than this fail"),
                       Param("done_at", "any", required=True, direction="out", doc="entry for the finishing time")])
class CountDown(Leaf):
    """Counts ticks; an example of each lifecycle method."""

    def initialise(self) -> None:
        self.left = self.p("ticks")
        if self.left > self.p("limit"):
            raise NodeFailure(f"{self.left} ticks is more than the limit of {self.p('limit')}")

    def update(self) -> Status:
        self.left -= 1
        if self.left > 0:
            self.feedback_message = f"{self.left} to go"
            return Status.RUNNING
        self.write("done_at", self.context.clock.now())
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.feedback_message = "halted"  # a node that started a motion would stop the arm here


# checked against CountDown's parameters (a typo in them is a FILE:LINE:COLUMN error here, before any tick)
tree = load_tree(Path(__file__).with_suffix(".yaml"), context=Context(clock=SteppedClock()))
result = Runner(tree, rate=10).run()
print(f"{tree.name}: {result.status.name} after {result.ticks} ticks; done_at = {tree.blackboard.get('/done_at'):.1f} s")
raise SystemExit(result.exit_code)
