"""The public toolkit for node types that move the arm (the robot node types and `skills`' `Skill` use it).

- `MotionLeaf`: the base of a motion node: RUNNING while its planned steps run, with the progress as
  feedback; fails with the driver's message when a command is refused or a motion ends in an error;
  halted (a Timeout, a ReactiveSequence, Ctrl-C), it stops the arm.
- `Step`, `trajectory_step`, `move_step`, `gripper_step`: the motions a MotionLeaf plans, each prepared
  (checked) before it starts.
- `pose_parts`, `straight_move`, `command_gripper`, `closing_for`, `POSE_OFFSET`: reading a pose port, a
  straight move (round what vision located), the gripper.
- `TcpTrajectory`, `Fit`, `time_path`, `check_trajectory`, `TrajectoryRefused`, `SceneCollision`, `GRIPPER_OPEN`:
  trajectories and their checks; `EXECUTION_RANGES`: the thesis' ranges of the execution parameters.

Motions are handed to the robot as geometry with nominal timing (`Fit`): the driver times them
(`drivers.execution.time_path`), and the robot says whether a motion needs a move to its start
(`Robot.starts_near`).

Other parts import these names from here, not from the modules that define them.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.core.context import declare_service
from bt_runtime.core.registry import Param
from bt_runtime.nodes.base import Leaf, NodeFailure

from . import gripper, known_scene
from .detour import detours
from .execution import Fit, TcpTrajectory, as_path, check_trajectory, plan_move, time_path
from .robot import EXECUTION_RANGES, Motion, Robot, RobotError, TrajectoryRefused
from .scene_check import SceneCollision

if TYPE_CHECKING:
    from .rearm import OperatorRequest

__all__ = ["EXECUTION_RANGES", "GRIPPER_OPEN", "POSE_OFFSET", "Fit", "MotionLeaf", "SceneCollision", "Step", "TcpTrajectory",
           "TO_START", "TrajectoryRefused", "check_trajectory", "closing_for", "command_gripper", "gripper_step",
           "last_gripper_command", "move_step", "pose_parts", "straight_move", "time_path", "trajectory_step"]

GRIPPER_OPEN = int(gripper.OPEN)  # the default of an opening command

# plans and preparations computed off the tick thread (MotionLeaf in real time): one at a time, in order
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
    known_scene.gripper_commanded(robot, float(position))
    return motion


def last_gripper_command(robot) -> float | None:
    """The last position `command_gripper` sent to `robot`, or None when none was."""
    return _GRIPPER_COMMANDS.get(robot)


def straight_move(robot, position, orientation, speed=None, acc=None, scene=None) -> Callable[[], Motion]:
    """A straight jerk-limited move from the commanded pose, handed to the robot with nominal timing (the
    driver slows it where a joint needs it: a big wrist turn at full Cartesian speed); returns the function
    that starts it. A driver that `prepares_ahead` is asked here; another refuses only when a motion
    starts. With `scene` (a KnownScene) the move carries its snapshot, and one that would touch a located
    object (SceneCollision) is tried by the raised detours of `drivers.detour` instead; refused by all, the
    move fails with the straight one's reason."""
    def first_accepted(attempt):
        snapshot = None if scene is None else scene.snapshot()
        start, fit = robot.commanded_pose(), Fit(speed, acc)
        try:
            return attempt(replace(plan_move(start, (position, orientation), robot.limits, speed, acc),
                                   scene=snapshot, fit=fit))
        except SceneCollision as exc:
            for detour in detours(start, (position, orientation), robot.limits, speed, acc):
                try:
                    return attempt(replace(detour, scene=snapshot, fit=fit))
                except TrajectoryRefused:
                    pass
            raise exc from None   # higher is no way round it
    if robot.prepares_ahead:
        return first_accepted(robot.prepare).start
    return lambda: first_accepted(robot.execute)


@dataclass(frozen=True)
class Step:
    """One motion of a MotionLeaf. `prepare()` plans and checks it from where the arm is when the step
    before has ended, moving nothing (in real time it runs in the planner thread); it returns the
    function that starts it, called on the tick thread. `resume(progress)`: the steps that finish it from
    where the arm is after an interruption at `progress` (None: the step again, from there)."""

    label: str
    prepare: Callable[[], Callable[[], Motion]]
    resume: Callable[[float], list[Step]] | None = None


TO_START = "to start"   # the label of a move to a motion's start (not part of a learned motion: a correction leaves it out)
RESUME_WINDOW = 0.1  # a resumed trajectory goes on from the sample nearest the arm at least this much before `progress`


def trajectory_step(label: str, robot, trajectory, scene=None) -> Step:
    """Execute `trajectory`, prepared (checked, solved) by the driver ahead of its start, with `scene`'s
    snapshot (a KnownScene: `drivers.scene_check`) taken then; resumed after an interruption with the rest
    of it (`rest_of`) after a straight move back onto it."""
    def resume(progress: float) -> list[Step]:
        rest = rest_of(trajectory, robot.commanded_pose()[0], progress)
        return [move_step(f"{label}: back onto its path", robot, rest.position[0], rest.orientation[0], scene=scene),
                trajectory_step(label, robot, rest, scene)]

    def prepare():
        path = trajectory if scene is None else replace(as_path(trajectory), scene=scene.snapshot())
        return robot.prepare(path).start
    return Step(label, prepare, resume)


def rest_of(trajectory, here, progress: float) -> TcpTrajectory:
    """What is left of `trajectory` after an interruption at `progress` (its share of the time) with the TCP
    at `here`: from the sample nearest `here` that is not before `progress` less RESUME_WINDOW (a path that
    passes a point twice, a shake, goes on from the later pass), at least two samples."""
    path = as_path(trajectory)
    share = (path.t - path.t[0]) / max(path.duration, 1e-9)
    candidates = np.nonzero(share[:-1] >= progress - RESUME_WINDOW)[0]
    if not len(candidates):
        candidates = np.array([len(share) - 2])
    k = int(candidates[np.argmin(np.linalg.norm(path.position[candidates] - np.asarray(here), axis=1))])
    return TcpTrajectory(path.t[k:] - path.t[k], path.position[k:], path.orientation[k:],
                         None if path.gripper is None else path.gripper[k:], fit=path.fit)


def move_step(label: str, robot, position, orientation, speed=None, acc=None, scene=None) -> Step:
    """A straight move to a pose (`straight_move`), checked against `scene` (a KnownScene) if given."""
    return Step(label, lambda: straight_move(robot, position, orientation, speed, acc, scene))


def gripper_step(label: str, robot, position: Callable[[], float]) -> Step:
    """A gripper command; `position()` is read when it starts, on the tick thread."""
    return Step(label, lambda: lambda: command_gripper(robot, position()))


declare_service("robot", "an arm: --robot sim, xarm (with --ip) or remote (a driver on the bus)", Robot)


class MotionLeaf(Leaf):
    """Runs the steps of its plan one after the other, RUNNING while they run, the progress as feedback.

    `plan()` reads what the motion needs (the ports, the blackboard, the robot) on the tick thread and
    returns a function that computes the steps from what was read. Planning a step and preparing it
    (checking it against the limits, solving its joints: tens of milliseconds) is compute only: when the
    clock runs in real time and the robot `prepares_ahead` (the simulated arm) it happens in a planner
    thread while the node is RUNNING ("planning"), so no
    tick holds the tree (its heartbeats, its other branches); each motion still starts on the tick thread.
    In stepped time it happens within the tick, so a run still repeats exactly for a seed."""

    expected_errors = (RobotError,)
    needs = ("robot",)

    def robot(self):
        return self.service("robot")

    def plan(self) -> Callable[[], list[Step]]:
        """Read the inputs now, on the tick thread; return the function computing the steps from them."""
        raise NotImplementedError

    def initialise(self) -> None:
        self._motion: Motion | None = None
        self._steps: list[Step] = []
        self._pending: Future | None = None
        self._starting = False
        self._index = -1
        self._operator: OperatorRequest | None = None
        self.scene = known_scene.of(self.context)   # what motions are checked against (None: no vision)
        self.progress = 0.0
        self.feedback_message = "planning"
        compute = self.plan()

        def first():
            steps = list(compute())
            return steps, steps[0].prepare()
        try:
            self._prepare(first)
        except TrajectoryRefused as exc:
            if not self._offered(exc):
                raise

    def _prepare(self, work: Callable[[], tuple[list[Step], Callable[[], Motion]]]) -> None:
        """Compute the next step (steps and its start) now, or, in real time on a robot that `prepares_ahead`,
        in the planner thread. On the others (the xArm, the remote robot) it stays on the tick: with it off
        the tick, a remote run halted by a full disk left the arm moving 1.2-1.6 s (tests/bus/test_faults.py),
        a cause not yet found."""
        if self.context.clock.realtime and self.robot().prepares_ahead:
            self._pending = _PLANNER.submit(work)
        else:
            self._start(*work())

    def _start(self, steps: list[Step], start: Callable[[], Motion]) -> None:
        self._steps, self._index = steps, self._index + 1
        self._label = steps[self._index].label
        self._starting = True   # a deadline may cut the tick short in start(): terminate stops the arm
        self._motion = start()
        self._starting = False

    def _ready(self) -> bool:
        """Whether the next step has started: its preparation in the planner thread has finished."""
        if self._pending is not None:
            if not self._pending.done():
                return False
            pending, self._pending = self._pending, None
            self._start(*pending.result())   # its NodeFailure or refusal is raised here, on the tick
        return True

    def update(self) -> Status:
        taken = self._taken_over()
        if taken is not None:
            return taken
        if self._operator is not None and not self._operator_done():
            return Status.RUNNING
        try:
            return self._steps_status()
        except TrajectoryRefused as exc:
            if not self._offered(exc):
                raise
            return Status.RUNNING

    def _steps_status(self) -> Status:
        """The node's status from its steps: each started once prepared, the next once one is done."""
        while self._ready():
            motion = self._motion
            n = len(self._steps)
            if motion.running:
                self.progress = (self._index + motion.progress) / n
                self.feedback_message = f"{self._label}: {10 * int(10 * motion.progress)}%" + (  # 10% steps
                    f" (step {self._index + 1} of {n})" if n > 1 else "")
                return Status.RUNNING
            if motion.status == "interrupted" and self._ask_operator(motion):
                return Status.RUNNING
            if motion.status != "done":
                raise NodeFailure(f"{self._label} {motion.status}" + (f": {motion.error}" if motion.error else ""))
            if self._index + 1 == n:
                self.progress = 1.0
                self.feedback_message = f"{self._label}: done"
                return Status.SUCCESS
            step = self._steps[self._index + 1]
            self.feedback_message = f"{step.label}: planning"
            self._prepare(lambda steps=self._steps, step=step: (steps, step.prepare()))
        return Status.RUNNING

    def _taken_over(self) -> Status | None:
        """With service "corrections" (`run --corrections`, drivers.teach.correct) a person may take the arm
        over from this node: the node's status while they have it, None while they have not (the node goes on)."""
        corrections = self.context.services.get("corrections")
        return None if corrections is None else corrections.update(self, getattr(self, "_label", None))

    def _offered(self, refused: TrajectoryRefused) -> bool:
        """A step refused before it moved: with service "corrections", offered to the person to take over
        (the node then RUNNING, `_taken_over` deciding it) instead of failing; False: the node fails."""
        corrections = self.context.services.get("corrections")
        return corrections is not None and corrections.refused(self, str(refused))

    def _ask_operator(self, motion: Motion) -> bool:
        """The arm stopped obeying mid-step: with an operator to re-arm it (service "rearm", `run
        --on-interrupt ask`), ask, and resume the step once re-armed; False: the node fails."""
        rearm = self.context.services.get("rearm")
        if rearm is None:
            return False
        self._operator = rearm.ask(self.context, self.robot(), motion.error or "the arm was interrupted", self.name)
        self._resume_at = (self._index, motion.progress)
        self.feedback_message = self._operator.waiting_for()
        return True

    def _operator_done(self) -> bool:
        """Whether the operator has re-armed the arm (the interrupted step is then prepared again, resumed
        from where the arm is); NodeFailure when they refused."""
        operator = self._operator
        self.feedback_message = operator.waiting_for()
        if not operator.rearmed():
            return False
        self._operator = None
        index, progress = self._resume_at
        step = self._steps[index]
        resumed = step.resume(progress) if step.resume is not None else [step]
        self._steps = [*self._steps[:index], *resumed, *self._steps[index + 1:]]
        self._index = index - 1
        self.feedback_message = f"{resumed[0].label}: planning"
        self._prepare(lambda steps=self._steps, first=resumed[0]: (steps, first.prepare()))
        return True

    def terminate(self, new_status: Status) -> None:
        operator = getattr(self, "_operator", None)
        if operator is not None:
            operator.withdraw(f"{self.name} was halted")
            self._operator = None
        pending, motion = getattr(self, "_pending", None), getattr(self, "_motion", None)
        if pending is not None:
            pending.cancel()   # a step still being prepared only computes: nothing has moved for it
        if new_status == Status.INVALID and (getattr(self, "_starting", False) or
                                             motion is not None and motion.running):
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
