"""Robot node types: `MoveTo`, `GripperOpen`, `GripperClose`, `IsHolding` (service "robot"), `SceneSetup`.

They are built on `drivers.motion` (`MotionLeaf` and its helpers), as the `Skill` node of skills is.
"""

from __future__ import annotations

from py_trees.common import Status

from bt_runtime.errors import UserError
from bt_runtime.nodes.base import Leaf, NodeFailure
from bt_runtime.registry import Param, register_node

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

EMPTY_CLOSED = 30      # vendor units: a gripper closed on nothing reads below this
BLOCKED = 30           # vendor units: fingers this far short of the commanded closing are held up by something
HOLD_MARGIN = 60       # vendor units above an object's width still counted as holding it
CONTAINERS = ("bottle_a", "bottle_b", "glass")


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


@register_node("SceneSetup", kind="action", params=[
    Param("uncap", "array", default=[], doc="containers to open (bottle_a, bottle_b, glass)"),
    Param("cap", "array", default=[], doc="containers to close (the cell's capping station)")],
    doc="In simulation, opens or closes containers the way a task without a helper assumes; on the real "
        "arm it does nothing (the cell is assumed set up so).")
class SceneSetup(Leaf):
    def update(self) -> Status:
        cell = self.context.services.get("sim")
        if cell is None:
            self.feedback_message = "not simulated: the cell is assumed set up"
            return Status.SUCCESS
        for key, wanted, act in (("uncap", False, cell.remove_cap), ("cap", True, cell.put_cap)):
            for container in self.p(key) or []:
                if container not in CONTAINERS:
                    raise NodeFailure(f"{key}: '{container}' has no cap (containers: {', '.join(CONTAINERS)})")
                if cell.is_capped(container) != wanted:
                    act(container)
        return Status.SUCCESS
