"""Node types for the core tests (loaded through a tree file's `plugins:`): they log what happens to them."""

from __future__ import annotations

import os
import threading
import time

from py_trees.common import Status

from bt_runtime import Leaf, Param, register_node

EVENTS: list[tuple] = []


@register_node("Scripted", kind="action", params=[
    Param("script", "array", default=["SUCCESS"], ref=False, doc="statuses returned on successive ticks; "
          "the last repeats")])
class Scripted(Leaf):
    """Returns the statuses of `script` in turn, restarting each time it is started; logs every call."""

    def initialise(self) -> None:
        self.step = 0
        EVENTS.append(("init", self.name))

    def update(self) -> Status:
        script = self.args.literal("script")
        status = Status[script[min(self.step, len(script) - 1)]]
        self.step += 1
        EVENTS.append(("tick", self.name, status.name))
        return status

    def terminate(self, new_status: Status) -> None:
        EVENTS.append(("terminate", self.name, new_status.name))


@register_node("TouchOnHalt", kind="action", params=[Param("path", "string", required=True)])
class TouchOnHalt(Leaf):
    """Running forever; writes `path` when halted (stands in for a driver stopping the arm)."""

    def update(self) -> Status:
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            with open(self.p("path"), "w") as f:
                f.write("halted\n")


@register_node("CrashAt", kind="action", params=[Param("tick", "integer", required=True)])
class CrashAt(Leaf):
    """Writes a blackboard entry every tick and kills the process (no clean-up) on its `tick`-th tick."""

    def initialise(self) -> None:
        self.count = 0

    def update(self) -> Status:
        self.count += 1
        self.args.scope.set("count", self.count)
        if self.count == self.p("tick"):
            os._exit(3)
        return Status.RUNNING


@register_node("StorePose", kind="action", params=[
    Param("pose", "pose", required=True), Param("out", "any", required=True, direction="out")])
class StorePose(Leaf):
    """Writes the pose it was given (as a node reads it) to `out`, then succeeds."""

    def update(self) -> Status:
        self.write("out", self.p("pose"))
        return Status.SUCCESS


BLOCKED: list[float] = []  # time.monotonic() at which each Block started blocking


@register_node("Block", kind="action", params=[
    Param("seconds", "number", doc="wall seconds to block for (default: for ever)")])
class Block(Leaf):
    """Blocks inside its first tick (a hung call: a sleep, or a wait nobody ends), then succeeds."""

    def update(self) -> Status:
        BLOCKED.append(time.monotonic())
        if self.has("seconds"):
            time.sleep(self.p("seconds"))
        else:
            threading.Event().wait()
        return Status.SUCCESS
