"""The one robot interface, the same for the MuJoCo cell and the real xArm6.

Behaviour-tree leaves use only this. Units are SI; orientations are xyzw quaternions (scipy's order);
the gripper is in the vendor's units, 0 closed to 850 open. Motions return at once with a `Motion`
handle; a simulator advances them when the runner's stepped clock steps it.

Trajectory listeners (`add_trajectory_listener`) hear of each motion a robot accepts, with its planned
path: every driver's `execute` and `move_to` tell them (the base class wraps each subclass's own).
"""

from __future__ import annotations

import functools
import logging
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

log = logging.getLogger("drivers.robot")


class RobotError(Exception):
    """A controller error or a refused command; `code` is the controller's code when there is one."""

    def __init__(self, message: str, code: int | None = None):
        super().__init__(message)
        self.code = code


class TrajectoryRefused(RobotError):
    """A command that would leave the workspace, speed, acceleration or joint limits: nothing moved."""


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
    """Progress of one command. `status` is "running", "done", "stopped" or "error"."""

    status: str = "running"
    progress: float = 0.0
    error: str | None = None
    duration: float = 0.0
    history: list = field(default_factory=list, repr=False)

    @property
    def running(self) -> bool:
        return self.status == "running"


@dataclass(frozen=True)
class PlannedMotion:
    """A motion a robot accepted, as its trajectory listeners hear of it."""

    start: RobotState          # the state when the command came
    position: np.ndarray       # (M, 3) the planned TCP path: the trajectory `execute` was given, or a
    orientation: np.ndarray    # (M, 4)   `move_to` the driver planned without its `execute`: start, target
    t: np.ndarray | None       # (M,) s of the trajectory; None for a start and a target
    motion: Motion


TrajectoryListener = Callable[[PlannedMotion], None]
_commands = threading.local()   # `frames`: the listened-to commands running in this thread, innermost last


def _argument(args: tuple, kwargs: dict, index: int, name: str):
    return args[index] if len(args) > index else kwargs[name]


def _telling(name: str, method):
    """`method` (a driver's own `execute` or `move_to`) telling the robot's trajectory listeners of the
    motion it started. Only the innermost command tells: a `move_to` that runs the driver's `execute`
    is one motion, with the trajectory `execute` was given."""
    @functools.wraps(method)
    def command(self, *args, **kwargs):
        listeners = self._trajectory_listeners
        if not listeners:
            return method(self, *args, **kwargs)
        try:
            start = self.state()
        except RobotError:   # no state to tell from now (a silent remote driver): the command decides alone
            return method(self, *args, **kwargs)
        frames = _commands.__dict__.setdefault("frames", [])
        frame = [self, False]   # [robot, told]
        frames.append(frame)
        try:
            motion = method(self, *args, **kwargs)
        finally:
            frames.pop()
        if frame[1]:
            return motion
        for outer in frames:
            if outer[0] is self:
                outer[1] = True
        if name == "execute":
            path = _argument(args, kwargs, 0, "trajectory")
            position, orientation, t = path.position, path.orientation, getattr(path, "t", None)
        else:
            position = [start.position, _argument(args, kwargs, 0, "position")]
            orientation, t = [start.orientation, _argument(args, kwargs, 1, "orientation")], None
        planned = PlannedMotion(start, np.asarray(position, float), np.asarray(orientation, float),
                                None if t is None else np.asarray(t, float), motion)
        for listener in listeners:
            try:
                listener(planned)
            except Exception:  # noqa: BLE001 - the arm is moving: the command must not look refused
                log.exception("a trajectory listener failed on %s's %s", type(self).__name__, name)
        return motion
    return command


class Robot(ABC):
    """An arm with a two-finger gripper."""

    limits: Limits
    _trajectory_listeners: tuple[TrajectoryListener, ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name in ("execute", "move_to"):
            method = cls.__dict__.get(name)
            if method is not None and not getattr(method, "__isabstractmethod__", False):
                setattr(cls, name, _telling(name, method))

    def add_trajectory_listener(self, fn: TrajectoryListener) -> None:
        """Call `fn(planned)` (a PlannedMotion) for each motion `execute` or `move_to` starts, in the thread
        that commanded it, after the robot accepted it; a listener that raises is logged."""
        self._trajectory_listeners = (*self._trajectory_listeners, fn)

    def remove_trajectory_listener(self, fn: TrajectoryListener) -> None:
        """Stop calling `fn` (added by `add_trajectory_listener`)."""
        self._trajectory_listeners = tuple(f for f in self._trajectory_listeners if f != fn)

    @abstractmethod
    def state(self) -> RobotState:
        """The latest state."""

    def sample(self) -> RobotState:
        """A fresh measurement for recording; drivers whose `state()` is a cached report read afresh."""
        return self.state()

    @abstractmethod
    def execute(self, trajectory: TrajectoryLike) -> Motion:
        """Check the trajectory against the limits (raise TrajectoryRefused, nothing moves), then start it."""

    @abstractmethod
    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        """Jerk-limited motion of the TCP to a pose, checked like `execute`."""

    @abstractmethod
    def stop(self) -> None:
        """Decelerate to rest within the acceleration limits and cancel the current motion."""

    @abstractmethod
    def gripper(self, position: float) -> Motion:
        """Command the gripper (0 closed .. 850 open); returns at once."""

    def close(self) -> None:
        """Stop and release the connection."""
        self.stop()
