"""The public toolkit for node types that move the arm (the robot node types and `skills`' `Skill` use it).

- `MotionLeaf`: the base of a motion node: RUNNING while its planned steps run, with the progress as
  feedback; fails with the driver's message when a command is refused or a motion ends in an error;
  halted (a Timeout, a ReactiveSequence, Ctrl-C), it stops the arm.
- `pose_parts`, `commanded_pose`, `move_slow_enough`, `command_gripper`, `closing_for`, `POSE_OFFSET`:
  reading a pose port, where a new motion starts, a straight move within the limits, the gripper.
- `TcpTrajectory`, `check_trajectory`, `retime`, `TOLERANCE`, `TrajectoryRefused`, `GRIPPER_OPEN`: trajectories and
  their checks.

Other parts import these names from here, not from the modules that define them.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace

import numpy as np
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.nodes.base import Leaf, NodeFailure
from bt_runtime.registry import Param

from . import gripper
from .execution import TOLERANCE, TcpTrajectory, check_trajectory, plan_move, retime
from .robot import Motion, RobotError, TrajectoryRefused

__all__ = ["GRIPPER_OPEN", "POSE_OFFSET", "TOLERANCE", "MotionLeaf", "TcpTrajectory", "Step", "TrajectoryRefused", "check_trajectory",
           "closing_for", "command_gripper", "commanded_pose", "last_gripper_command", "move_slow_enough",
           "pose_parts", "retime"]

GRIPPER_OPEN = int(gripper.OPEN)  # the default of an opening command
SLOWER = (1.0, 0.5, 0.25)  # the limit scales move_slow_enough tries in turn while the driver refuses the motion

Step = tuple[str, Callable[[], Motion]]
# plans computed off the tick thread (MotionLeaf.background_plan): one at a time, in submission order
_PLANNER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="motion-planner")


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


def last_gripper_command(robot) -> float | None:
    """The last position `command_gripper` sent to `robot`, or None when none was."""
    return _GRIPPER_COMMANDS.get(robot)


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
    Motion (called only when the previous one is done, so it can plan from where the arm then is).

    A node whose planning is long (a learned skill's) offers `background_plan()`: when the clock runs in
    real time the steps are computed in a planner thread while the node is RUNNING ("planning"), so no
    tick holds the tree (its heartbeats, its other branches) for the planning's tens of milliseconds;
    the motions still start on the tick thread. In stepped time it plans within the tick, so a run
    still repeats exactly for a seed."""

    expected_errors = (RobotError,)

    def robot(self):
        return self.context.service("robot")

    def plan(self) -> Iterable[Step]:
        raise NotImplementedError

    def background_plan(self) -> Callable[[], list[Step]] | None:
        """None (plan within the tick), or a function computing the steps that may run in another
        thread: it reads the blackboard and the robot here, on the tick thread, and the function only
        computes from what was read."""
        return None

    def initialise(self) -> None:
        self._motion: Motion | None = None
        self._steps: list[Step] | None = None
        self._planning: Future | None = None
        self._index = -1
        self.progress = 0.0
        work = self.background_plan() if self.context.clock.realtime else None
        if work is None:
            self._steps = list(self.plan())
            self._next()
        else:
            self._planning = _PLANNER.submit(work)

    def _planned(self) -> bool:
        """Whether the steps are there (and the first one started): the background plan has finished."""
        if self._steps is None:
            if not self._planning.done():
                self.feedback_message = "planning"
                return False
            self._steps = self._planning.result()   # its NodeFailure or refusal is raised here, on the tick
            self._next()
        return True

    def _next(self) -> None:
        self._index += 1
        label, start = self._steps[self._index]
        self._label = label
        self._motion = start()

    def update(self) -> Status:
        if not self._planned():
            return Status.RUNNING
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
        planning = getattr(self, "_planning", None)
        if planning is not None:
            planning.cancel()   # a plan still computing only computes: nothing has moved for it
        # RUNNING with steps but no motion: a deadline cut the tick short while it started one
        # (bt_runtime.deadline)
        if new_status == Status.INVALID and (motion.running if motion is not None else
                                             self.status == Status.RUNNING and self._steps is not None):
            self.robot().stop()


POSE_OFFSET = Param("offset", "array", doc="[dx, dy, dz] m added to the pose's position (base frame)")


def closing_for(context, name: str) -> int:
    """The glossary's gripper closing for object `name` (NodeFailure if unknown or not graspable)."""
    glossary = context.services.get("glossary")
    if glossary is None:
        raise NodeFailure(f"no glossary service to look up '{name}' (the perception part adds it)")
    spec = glossary.get(name)
    if spec.gripper_closing is None:
        raise NodeFailure(f"{name} cannot be grasped: the glossary gives it no gripper_closing")
    return int(spec.gripper_closing)
