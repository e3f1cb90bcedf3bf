"""Robot node types: `MoveTo`, `GripperOpen`, `GripperClose`, `IsHolding` (service "robot"), `CapContainer`
(service "capping_station").

They are built on `drivers.motion` (`MotionLeaf` and its helpers), as the `Skill` node of skills is.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from py_trees.common import Status

from bt_runtime.core.context import declare_service
from bt_runtime.core.registry import Param, register_node
from bt_runtime.nodes.base import Leaf, NodeFailure
from bt_runtime.util.errors import UserError

from . import gripper
from .motion import (
    GRIPPER_OPEN,
    POSE_OFFSET,
    MotionLeaf,
    closing_for,
    gripper_step,
    last_gripper_command,
    move_step,
    pose_parts,
)
from .robot import RobotError


@runtime_checkable
class CappingStation(Protocol):
    """What closes a container in the cell (the simulated cell's `drivers.sim.setup.CellCaps`)."""

    def cap(self, container: str) -> None: ...

EMPTY_CLOSED = 30      # vendor units: a gripper closed on nothing reads below this
BLOCKED = 30           # vendor units: fingers this far short of the commanded closing are held up by something
HOLD_MARGIN = 60       # vendor units above an object's width still counted as holding it


@register_node("MoveTo", kind="action", params=[
    Param("pose", "pose", required=True, doc="target TCP pose; without an orientation the tool keeps its own"),
    POSE_OFFSET,
    Param("tool_offset", "array", doc="[dx, dy, dz] m added in the pose's own frame ([0, 0, -0.1]: 10 cm "
                                      "back along the approach axis)"),
    Param("speed", "number", exclusive_minimum=0, doc="TCP speed limit m/s (default: the robot's limit)"),
    Param("acc", "number", exclusive_minimum=0, doc="TCP acceleration limit m/s^2 (default: the robot's limit)")],
    doc="Moves the TCP to `pose` in a straight line, jerk-limited.")
class MoveTo(MotionLeaf):
    def plan(self):
        robot = self.robot()
        position, orientation = pose_parts(robot, self.p("pose"), self.p("offset"), self.p("tool_offset"))
        speed, acc = self.p("speed"), self.p("acc")
        return lambda: [move_step("move", robot, position, orientation, speed, acc, self.scene)]


@register_node("GripperOpen", kind="action", params=[
    Param("position", "integer", default=GRIPPER_OPEN, minimum=0, maximum=GRIPPER_OPEN, doc=f"opening {gripper.CLOSED:g}..{gripper.OPEN:g} (vendor units)")],
    doc="Opens the gripper; success when it has stopped moving.")
class GripperOpen(MotionLeaf):
    def plan(self):
        robot, position = self.robot(), self.p("position")
        return lambda: [gripper_step("gripper open", robot, lambda: position)]


def _one_of_position_object(params: dict) -> list[str]:
    return ["give either 'position' or 'object', not both"] if {"position", "object"} <= set(params) else []


@register_node("GripperClose", kind="action", params=[
    Param("position", "integer", minimum=0, maximum=GRIPPER_OPEN, doc=f"closing {gripper.CLOSED:g}..{gripper.OPEN:g} (vendor units; default 0, fully closed)"),
    Param("object", "string", doc="close to this object's gripper_closing from the glossary")],
    check=_one_of_position_object,
    doc="Closes the gripper (to `position`, or the glossary's closing for `object`); success when it stops.")
class GripperClose(MotionLeaf):
    expected_errors = (RobotError, UserError)  # an unknown object name

    def plan(self):
        robot = self.robot()
        position = closing_for(self.context, self.p("object")) if self.has("object") else (self.p("position") or 0)
        return lambda: [gripper_step("gripper close", robot, lambda: position)]


@register_node("IsHolding", kind="condition", params=[
    Param("object", "string", doc="also require the opening to fit this object's width (glossary)")],
    doc="Success when something between the fingers stopped them short of the last closing command (or, "
        "with no command known, they are neither open nor shut), and, with `object`, the opening fits it.")
class IsHolding(Leaf):
    expected_errors = (UserError,)
    needs = ("robot", "glossary")

    def update(self) -> Status:
        robot = self.service("robot")
        opening = float(robot.state().gripper)
        command = last_gripper_command(robot)
        holding = EMPTY_CLOSED < opening < GRIPPER_OPEN - HOLD_MARGIN and (command is None or opening > command + BLOCKED)
        if holding and self.has("object"):
            glossary = self.service("glossary")
            width = gripper.from_metres(glossary.get(self.p("object")).width)
            holding = 0.5 * width <= opening <= width + HOLD_MARGIN
        self.feedback_message = f"gripper at {opening:.0f}"
        return Status.SUCCESS if holding else Status.FAILURE


declare_service("capping_station", "a capping station: the simulated cell has one (the real cell does not: there "
                "the person puts the lid on, as in prepare_mixture_hrc)", CappingStation)


@register_node("CapContainer", kind="action", params=[
    Param("container", "string", required=True, doc="the container to close: bottle_a, bottle_b or glass")],
    doc="The cell's capping station puts the container's cap or lid on, wherever it stands (the simulated "
        "cell's; the real cell has none, and a tree using it is refused before its first tick there).")
class CapContainer(Leaf):
    needs = ("capping_station",)

    def update(self) -> Status:
        station = self.service("capping_station")
        try:
            station.cap(self.p("container"))
        except ValueError as exc:
            raise NodeFailure(str(exc)) from None
        self.feedback_message = f"{self.p('container')} capped"
        return Status.SUCCESS
