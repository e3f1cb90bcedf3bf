"""The one robot interface, the same for the MuJoCo cell and the real xArm6.

Behaviour-tree leaves use only this. Units are SI; orientations are xyzw quaternions (scipy's order);
the gripper is in the vendor's units, 0 closed to 850 open. Motions return at once with a `Motion`
handle; a simulator advances them when the runner's stepped clock steps it.

A trajectory can also be checked ahead (`prepare`, which may run off the tick thread and moves nothing)
and started later (`start`, on the tick thread), so that a tick only starts what was already checked.

Trajectory listeners (`add_trajectory_listener`, the recorder's) hear of each motion a robot starts,
with its planned path: each driver calls `_tell` where its motions begin.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

log = logging.getLogger("drivers.robot")


class RobotError(Exception):
    """A controller error or a refused command; `code` is the controller's code when there is one."""

    def __init__(self, message: str, code: int | None = None):
        super().__init__(message)
        self.code = code


class TrajectoryRefused(RobotError):
    """A command that would leave the workspace, speed, acceleration or joint limits: nothing moved."""


class Interrupted(RobotError):
    """The arm stopped obeying this driver: someone else paused, stopped or reconfigured it, another
    program commanded it, or the link to it was lost. `kind` says which; the driver holds the arm and
    refuses motions until an operator re-arms it (`recover()`)."""

    def __init__(self, message: str, kind: str):
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Limits:
    """The configured safety envelope; every command is checked against it before anything moves."""

    workspace_min: tuple[float, float, float] = (0.15, -0.45, 0.0)
    workspace_max: tuple[float, float, float] = (0.70, 0.45, 0.60)
    max_tcp_speed: float = 0.30        # m/s
    max_tcp_acc: float = 1.5           # m/s^2
    max_tcp_jerk: float = 10.0         # m/s^3
    max_angular_speed: float = 2.0     # rad/s
    max_angular_acc: float = 8.0       # rad/s^2
    max_joint_speed: float = 2.14      # rad/s (MoveIt's figure for the xArm6)
    singularity_margin: float = 0.10   # rad: |joint5| and the elbow kept at least this far from 0
    # rad, (low, high) per joint: the connected arm's own ranges (the xArm driver sets them from its serial
    # number); None: the xArm6 ranges of `drivers.kinematics.JOINT_LIMITS`
    joint_limits: tuple[tuple[float, float], ...] | None = None
    # (m, rad): how far from the commanded pose a trajectory may start, for every driver (the xArm's one servo
    # step: 2 mm in 1/150 s is the TCP speed limit); a motion starting further is moved to first
    start_tolerance: tuple[float, float] = (0.002, 0.02)

    def within_start_tolerance(self, a, b) -> bool:
        """Whether poses `a` and `b` (position, xyzw) are within `start_tolerance` of each other."""
        gap, turn = pose_gap(a, b)
        return gap <= self.start_tolerance[0] and turn <= self.start_tolerance[1]


def pose_gap(a, b) -> tuple[float, float]:
    """Distance (m) and angle (rad) between two poses (position, xyzw)."""
    turn = (Rotation.from_quat(np.asarray(a[1], float)).inv() * Rotation.from_quat(np.asarray(b[1], float))).magnitude()
    return float(np.linalg.norm(np.asarray(a[0], float) - np.asarray(b[0], float))), float(turn)


# The thesis' execution parameters and the ranges it gives them (its Table 4.6): SPEED and ACC of a motion
# (m/s, m/s^2; the table's mm/s), and the waypoint post-processing's blending radius and thinning (mm, deg).
EXECUTION_RANGES = {"speed": (0.07, 0.30), "acc": (0.3, 1.0), "blend_radius_mm": (10.0, 30.0),
                    "dist_min_mm": (10.0, 30.0), "dist_min_deg": (1.0, 3.0)}


@dataclass
class RobotState:
    """A snapshot of the robot."""

    time: float
    joints: np.ndarray            # (6,) rad
    position: np.ndarray          # (3,) TCP position in the base frame, m
    orientation: np.ndarray       # (4,) TCP orientation, xyzw
    gripper: float                # 0 closed .. 850 open
    moving: bool = False
    error: str | None = None
    error_code: int = 0


class TrajectoryLike(Protocol):
    """What `Robot.execute` takes (a `skills.Trajectory` is one): times and TCP poses, optional gripper."""

    t: np.ndarray            # (M,) s, increasing
    position: np.ndarray     # (M, 3) m
    orientation: np.ndarray  # (M, 4) xyzw


@dataclass
class Motion:
    """Progress of one command. `status` is "running", "done", "stopped", "error" or "interrupted" (the
    arm stopped obeying this driver: `Interrupted`)."""

    status: str = "running"
    progress: float = 0.0
    error: str | None = None
    duration: float = 0.0
    history: list = field(default_factory=list, repr=False)

    @property
    def running(self) -> bool:
        return self.status == "running"


@dataclass(eq=False)
class Prepared:
    """A trajectory `Robot.prepare` checked, to be started with `start()`."""

    robot: Robot
    trajectory: TrajectoryLike
    plan: Any = None  # what the driver computed ahead for `start` (None: it checks again there)

    def start(self) -> Motion:
        """Start the motion (on the tick thread); the driver re-checks what may have changed since."""
        return self.robot.start(self)


@dataclass(frozen=True)
class PlannedMotion:
    """A motion a robot started, as its trajectory listeners hear of it."""

    start: RobotState          # the state when it started
    position: np.ndarray       # (M, 3) the planned TCP path: the trajectory started, or for a `move_to`
    orientation: np.ndarray    # (M, 4)   the driver planned out of sight (a remote one), start and target
    t: np.ndarray | None       # (M,) s of the trajectory; None for a start and a target
    motion: Motion


TrajectoryListener = Callable[[PlannedMotion], None]


class Robot(ABC):
    """An arm with a two-finger gripper."""

    limits: Limits
    prepares_ahead = False   # whether `prepare` checks (and `start` needs no more than a re-check)
    _trajectory_listeners: tuple[TrajectoryListener, ...] = ()

    def add_trajectory_listener(self, fn: TrajectoryListener) -> None:
        """Call `fn(planned)` (a PlannedMotion) for each motion the robot starts, in the thread that started
        it; a listener that raises is logged."""
        self._trajectory_listeners = (*self._trajectory_listeners, fn)

    def remove_trajectory_listener(self, fn: TrajectoryListener) -> None:
        """Stop calling `fn` (added by `add_trajectory_listener`)."""
        self._trajectory_listeners = tuple(f for f in self._trajectory_listeners if f != fn)

    def _tell(self, motion: Motion, position, orientation, t=None) -> Motion:
        """Tell the trajectory listeners that `motion` started along the planned path (position, orientation,
        t); drivers call it where their motions begin. With `t` None, `position` and `orientation` are the
        target of a move planned out of sight, told as a line from the start. Listening never changes what
        the robot does: without a state to tell from, or with a listener that raises, the motion still runs."""
        listeners = self._trajectory_listeners
        if not listeners:
            return motion
        try:
            start = self.state()
        except RobotError:   # no state now (a silent remote driver): nothing to tell from
            return motion
        if t is None:
            position, orientation = [start.position, position], [start.orientation, orientation]
        planned = PlannedMotion(start, np.asarray(position, float), np.asarray(orientation, float),
                                None if t is None else np.asarray(t, float), motion)
        for listener in listeners:
            try:
                listener(planned)
            except Exception:  # noqa: BLE001 - the arm is moving: the command must not look refused
                log.exception("a trajectory listener failed on %s's motion", type(self).__name__)
        return motion

    @abstractmethod
    def state(self) -> RobotState:
        """The latest state."""

    def commanded_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Where a new trajectory must start (position, xyzw): the pose the driver last commanded when it
        keeps one, else the measured one."""
        state = self.state()
        return state.position, state.orientation

    def starts_near(self, position, orientation) -> bool:
        """Whether a trajectory starting at this pose needs no move to its start first: it is within
        `limits.start_tolerance` of the commanded pose, as every driver's check demands."""
        return self.limits.within_start_tolerance((position, orientation), self.commanded_pose())

    def sample(self) -> RobotState:
        """A fresh measurement for recording; drivers whose `state()` is a cached report read afresh."""
        return self.state()

    @abstractmethod
    def execute(self, trajectory: TrajectoryLike) -> Motion:
        """Check the trajectory against the limits (raise TrajectoryRefused, nothing moves), then start it."""

    def prepare(self, trajectory: TrajectoryLike) -> Prepared:
        """Check `trajectory` as `execute` will (TrajectoryRefused; nothing moves); it may run off the tick
        thread. A driver that does (`prepares_ahead`) keeps what it computed for `start`; this default
        checks nothing ahead: `start` executes, and the driver checks then, from joints it reads afresh."""
        return Prepared(self, trajectory)

    def start(self, prepared: Prepared) -> Motion:
        """Start a trajectory `prepare` checked; returns at once."""
        return self.execute(prepared.trajectory)

    @abstractmethod
    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        """Jerk-limited motion of the TCP to a pose, checked like `execute`."""

    @abstractmethod
    def stop(self) -> None:
        """Decelerate to rest within the acceleration limits and cancel the current motion."""

    def emergency_stop(self) -> None:
        """Stop as fast as the limits allow (a lease lost unasked); a driver without a faster brake stops."""
        self.stop()

    @abstractmethod
    def gripper(self, position: float) -> Motion:
        """Command the gripper (0 closed .. 850 open); returns at once."""

    def recover(self) -> None:
        """The operator's re-arm after an error or an interruption (`Interrupted`); a driver whose arm is
        never interrupted has nothing to re-arm."""
        raise RobotError(f"{type(self).__name__} has nothing to re-arm: it is never interrupted")

    def close(self) -> None:
        """Stop and release the connection."""
        self.stop()
