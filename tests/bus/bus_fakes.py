"""Test helpers: a kinematic stand-in for the robot and a driver serving it, free loopback ports, bus configs without scouting, waiting
for what another thread or process does."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from bt_runtime.bus.session import BusConfig, BusTimeout, LocalBus
from drivers.remote import RobotServer
from drivers.robot import Limits, Motion, Robot, RobotState, TrajectoryRefused


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout: float = 5.0):
    """Poll `predicate` until it gives a true value or `timeout` seconds pass; its last value."""
    end = time.monotonic() + timeout
    while not (value := predicate()) and time.monotonic() < end:
        time.sleep(0.01)
    return value


def wait_for(predicate, timeout: float = 5.0, what: str = "condition"):
    """`wait_until`, but an AssertionError naming `what` when it times out."""
    value = wait_until(predicate, timeout)
    if not value:
        raise AssertionError(f"timed out waiting for {what} ({timeout} s)")
    return value


# A subscription or a queryable reaches the other sessions some time after it is declared (longer on a
# loaded machine), so a first put or query may find no route: the two below try again until it does.
ROUTED_S = 10.0


def put_until_heard(bus, key: str, msg, heard, within: float = ROUTED_S):
    """Put `msg` on `key` every 0.1 s until `heard()` gives a true value or `within` s pass; its last value."""
    end = time.monotonic() + within
    while True:
        bus.put(key, msg)
        if (value := wait_until(heard, 0.1)) or time.monotonic() > end:
            return value


def query_until_answered(bus, key: str, msg=None, within: float = ROUTED_S, **options) -> list:
    """`bus.query(key, msg, **options)` again while it times out, for up to `within` s; its replies."""
    end = time.monotonic() + within
    while True:
        try:
            return bus.query(key, msg, **options)
        except BusTimeout:
            if time.monotonic() > end:
                raise


def loopback(listen: list[int] = (), connect: list[int] = (), **kw) -> BusConfig:
    return BusConfig(listen=[f"tcp/127.0.0.1:{p}" for p in listen],
                     connect=[f"tcp/127.0.0.1:{p}" for p in connect], multicast=False, **kw)


class PointRobot(Robot):
    """The TCP moves in a straight line at `speed` when `step(dt)` is called; stop() halts at once."""

    def __init__(self, speed: float = 0.1):
        self.limits = Limits()
        self.speed = speed
        self.t = 0.0
        self.position = np.array([0.3, 0.0, 0.3])
        self.orientation = np.array([1.0, 0.0, 0.0, 0.0])
        self.grip = 850.0
        self.stops = 0
        self._motion: Motion | None = None
        self._target = self.position
        self._start = self.position

    def state(self) -> RobotState:
        return RobotState(self.t, np.zeros(6), self.position.copy(), self.orientation.copy(), self.grip,
                          moving=bool(self._motion and self._motion.running))

    def _check(self, position) -> None:
        lo, hi = np.array(self.limits.workspace_min), np.array(self.limits.workspace_max)
        if np.any(position < lo) or np.any(position > hi):
            raise TrajectoryRefused(f"target {position.tolist()} outside the workspace")

    def move_to(self, position, orientation, speed=None, acc=None) -> Motion:
        position = np.asarray(position, float)
        self._check(position)
        self._start, self._target = self.position.copy(), position
        self._motion = Motion(duration=float(np.linalg.norm(position - self.position)) / (speed or self.speed))
        return self._motion

    def execute(self, trajectory) -> Motion:
        return self.move_to(np.asarray(trajectory.position)[-1], np.asarray(trajectory.orientation)[-1])

    def gripper(self, position: float) -> Motion:
        self.grip = float(position)
        return Motion(status="done", progress=1.0)

    def stop(self) -> None:
        self.stops += 1
        if self._motion is not None and self._motion.running:
            self._motion.status = "stopped"

    def step(self, dt: float) -> None:
        self.t += dt
        motion = self._motion
        if motion is None or not motion.running:
            return
        motion.progress = min(1.0, motion.progress + dt / max(motion.duration, 1e-9))
        self.position = self._start + motion.progress * (self._target - self._start)
        if motion.progress >= 1.0:
            motion.status = "done"


class Served:
    """A PointRobot served on `bus` (a new LocalBus by default), polled (and stepped) by a thread at 100 Hz."""

    def __init__(self, watchdog_s=0.2, bus=None):
        self.bus = bus or LocalBus()
        self.robot = PointRobot(speed=0.5)
        self.server = RobotServer(self.robot, self.bus, watchdog_s)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self):
        while not self._stop.wait(0.01):
            with self.server.lock:
                self.robot.step(0.01)
            self.server.poll()

    def close(self):
        self._stop.set()
        self.thread.join()
