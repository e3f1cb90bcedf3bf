"""Robot node types: `MoveTo`, `GripperOpen`, `GripperClose`, `IsHolding` (service "robot"), and
`MotionLeaf`, the base of every node that moves the arm (the `Skill` node too).

A motion node is RUNNING while its motions run, with the progress as feedback; it fails with the
driver's message when a command is refused or a motion ends in an error; halted (a Timeout, a
ReactiveSequence, Ctrl-C), it stops the arm.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.errors import UserError
from bt_runtime.nodes.base import Leaf, NodeFailure
from bt_runtime.registry import Param, register_node

from .execution import plan_move
from .robot import Motion, RobotError, TrajectoryRefused

GRIPPER_OPEN = 850
EMPTY_CLOSED = 30      # vendor units: a gripper closed on nothing reads below this
BLOCKED = 30           # vendor units: fingers this far short of the commanded closing are held up by something
HOLD_MARGIN = 60       # vendor units above an object's width still counted as holding it
CONTAINERS = ("bottle_a", "bottle_b", "glass")
SLOWER = (1.0, 0.5, 0.25)  # MoveTo's limit scales, tried in turn while the driver refuses the motion

Step = tuple[str, Callable[[], Motion]]


def pose_parts(robot, pose, offset=None, tool_offset=None) -> tuple[np.ndarray, np.ndarray]:
    """(position, quaternion) of a pose value (a mapping with `position` and optional `orientation`, or a
    7-vector); a missing orientation keeps the tool's current one; `offset` (3,) is added to the position
    in the base frame, `tool_offset` (3,) in the pose's own frame."""
    if isinstance(pose, dict):
        position, orientation = pose.get("position"), pose.get("orientation")
    else:
        flat = np.asarray(pose, dtype=float).reshape(-1)
        position, orientation = (flat[:3], flat[3:7]) if flat.size == 7 else (flat, None)
    try:
        position = np.asarray(position, dtype=float).reshape(3)
        if orientation is None:
            orientation = robot.state().orientation
        orientation = np.asarray(orientation, dtype=float).reshape(4)
        if offset is not None:
            position = position + np.asarray(offset, dtype=float).reshape(3)
        if tool_offset is not None:
            position = position + Rotation.from_quat(orientation).apply(np.asarray(tool_offset, dtype=float).reshape(3))
    except (TypeError, ValueError):
        raise NodeFailure(f"not a pose (position [x, y, z], orientation [qx, qy, qz, qw]): {pose!r}") from None
    return position, orientation


# The last gripper command per robot: the Robot interface reports the opening, not what was asked for, and
# "stopped short of the command" is what tells holding from closing on nothing.
_GRIPPER_COMMANDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def command_gripper(robot, position: float) -> Motion:
    """`robot.gripper(position)`, remembering the command for IsHolding."""
    motion = robot.gripper(position)
    _GRIPPER_COMMANDS[robot] = float(position)
    return motion


def commanded_pose(robot) -> tuple[np.ndarray, np.ndarray]:
    """Where a new trajectory must start: the commanded pose when the driver tells it, else the state."""
    if hasattr(robot, "commanded_pose"):
        return robot.commanded_pose()
    state = robot.state()
    return state.position, state.orientation


def move_slow_enough(robot, position, orientation, speed=None, acc=None) -> Motion:
    """A straight jerk-limited move, planned at the robot's limits and, while the driver refuses it
    (a big wrist turn can break the joint-speed limit at full Cartesian speed), at half and a quarter."""
    refusal = None
    for scale in SLOWER:
        limits = replace(robot.limits, max_tcp_speed=robot.limits.max_tcp_speed * scale,
                         max_angular_speed=robot.limits.max_angular_speed * scale,
                         max_tcp_acc=robot.limits.max_tcp_acc * scale,
                         max_angular_acc=robot.limits.max_angular_acc * scale)
        try:
            return robot.execute(plan_move(commanded_pose(robot), (position, orientation), limits, speed, acc))
        except TrajectoryRefused as exc:
            refusal = exc
    raise refusal


class MotionLeaf(Leaf):
    """Runs the steps of `plan()` one after the other: (label, start) pairs whose `start()` returns a
    Motion (called only when the previous one is done, so it can plan from where the arm then is)."""

    expected_errors = (RobotError,)

    def robot(self):
        return self.context.service("robot")

    def plan(self) -> Iterable[Step]:
        raise NotImplementedError

    def initialise(self) -> None:
        self._motion: Motion | None = None
        self._steps = list(self.plan())
        self._index = -1
        self.progress = 0.0
        self._next()

    def _next(self) -> None:
        self._index += 1
        label, start = self._steps[self._index]
        self._label = label
        self._motion = start()

    def update(self) -> Status:
        while True:
            motion = self._motion
            n = len(self._steps)
            if motion.running:
                self.progress = (self._index + motion.progress) / n
                self.feedback_message = f"{self._label}: {10 * int(10 * motion.progress)}%" + (  # 10% steps
                    f" (step {self._index + 1} of {n})" if n > 1 else "")
                return Status.RUNNING
            if motion.status != "done":
                raise NodeFailure(f"{self._label} {motion.status}" + (f": {motion.error}" if motion.error else ""))
            if self._index + 1 == n:
                self.progress = 1.0
                self.feedback_message = f"{self._label}: done"
                return Status.SUCCESS
            self._next()

    def terminate(self, new_status: Status) -> None:
        motion = getattr(self, "_motion", None)
        # RUNNING with no motion: a deadline cut the tick short while it started one (bt_runtime.deadline)
        if new_status == Status.INVALID and (motion.running if motion is not None else self.status == Status.RUNNING):
            self.robot().stop()


POSE_OFFSET = Param("offset", "array", doc="[dx, dy, dz] m added to the pose's position (base frame)")


@register_node("MoveTo", kind="action", params=[
    Param("pose", "pose", required=True, doc="target TCP pose; without an orientation the tool keeps its own"),
    POSE_OFFSET,
    Param("tool_offset", "array", doc="[dx, dy, dz] m added in the pose's own frame ([0, 0, -0.1]: 10 cm "
                                      "back along the approach axis)"),
    Param("speed", "number", minimum=0, doc="TCP speed limit m/s (default: the robot's limit)"),
    Param("acc", "number", minimum=0, doc="TCP acceleration limit m/s^2 (default: the robot's limit)")],
    doc="Moves the TCP to `pose` in a straight line, jerk-limited.")
class MoveTo(MotionLeaf):
    def plan(self):
        robot = self.robot()
        position, orientation = pose_parts(robot, self.p("pose"), self.p("offset"), self.p("tool_offset"))
        speed, acc = self.p("speed"), self.p("acc")
        yield "move", lambda: move_slow_enough(robot, position, orientation, speed, acc)


@register_node("GripperOpen", kind="action", params=[
    Param("position", "integer", default=GRIPPER_OPEN, minimum=0, doc="opening 0..850 (vendor units)")],
    doc="Opens the gripper; success when it has stopped moving.")
class GripperOpen(MotionLeaf):
    def plan(self):
        robot, position = self.robot(), self.p("position")
        yield "gripper open", lambda: command_gripper(robot, position)


def _one_of_position_object(params: dict) -> list[str]:
    return ["give either 'position' or 'object', not both"] if {"position", "object"} <= set(params) else []


def closing_for(context, name: str) -> int:
    """The glossary's gripper closing for object `name` (NodeFailure if unknown or not graspable)."""
    glossary = context.services.get("glossary")
    if glossary is None:
        raise NodeFailure(f"no glossary service to look up '{name}' (the perception part adds it)")
    spec = glossary.get(name)
    if spec.gripper_closing is None:
        raise NodeFailure(f"{name} cannot be grasped: the glossary gives it no gripper_closing")
    return int(spec.gripper_closing)


@register_node("GripperClose", kind="action", params=[
    Param("position", "integer", minimum=0, doc="closing 0..850 (vendor units; default 0, fully closed)"),
    Param("object", "string", doc="close to this object's gripper_closing from the glossary")],
    check=_one_of_position_object,
    doc="Closes the gripper (to `position`, or the glossary's closing for `object`); success when it stops.")
class GripperClose(MotionLeaf):
    expected_errors = (RobotError, UserError)  # an unknown object name

    def plan(self):
        robot = self.robot()
        position = closing_for(self.context, self.p("object")) if self.has("object") else (self.p("position") or 0)
        yield "gripper close", lambda: command_gripper(robot, position)


@register_node("IsHolding", kind="condition", params=[
    Param("object", "string", doc="also require the opening to fit this object's width (glossary)")],
    doc="Success when something between the fingers stopped them short of the last closing command (or, "
        "with no command known, they are neither open nor shut), and, with `object`, the opening fits it.")
class IsHolding(Leaf):
    expected_errors = (UserError,)

    def update(self) -> Status:
        robot = self.context.service("robot")
        opening = float(robot.state().gripper)
        command = _GRIPPER_COMMANDS.get(robot)
        holding = EMPTY_CLOSED < opening < GRIPPER_OPEN - HOLD_MARGIN and (command is None or opening > command + BLOCKED)
        if holding and self.has("object"):
            glossary = self.context.service("glossary")
            width = glossary.get(self.p("object")).width * 10_000  # m -> vendor units (850 for 85 mm)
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
