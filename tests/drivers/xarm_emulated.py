"""The real xarm-python-sdk against an emulated controller on its own loopback address (no fake SDK)."""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from drivers.xarm.emulator import XArmEmulator
from drivers.xarm.robot import XArmRobot

_hosts = itertools.count(1)


def next_host() -> str:
    """A loopback address of its own for each emulator (the SDK's ports are fixed); the second byte comes
    from the process id, so that test runs side by side do not meet."""
    n = next(_hosts)
    return f"127.{10 + os.getpid() % 240}.{n // 250}.{1 + n % 250}"


@contextmanager
def emulator_on(host: str, **options) -> Iterator[XArmEmulator]:
    """A running XArmEmulator on `host`; the tests skip (saying why) where port 502 may not be bound."""
    emulator = XArmEmulator(host, **options)
    try:
        emulator.start()
    except PermissionError as exc:
        emulator.close()
        pytest.skip(f"the emulated xArm needs port 502 (root or CAP_NET_BIND_SERVICE): {exc}")
    try:
        yield emulator
    finally:
        emulator.close()


@contextmanager
def emulated(seed: int | None = None, setup: Callable[[XArmEmulator], None] | None = None,
             emulator_options: dict | None = None, **robot_options) -> Iterator[tuple[XArmEmulator, XArmRobot]]:
    """An emulator (XArmEmulator `emulator_options`, with `setup(emulator)` applied before the driver
    connects) and an XArmRobot (`robot_options`) on it."""
    host = next_host()
    with emulator_on(host, seed=seed, **(emulator_options or {})) as emulator:
        if setup is not None:
            setup(emulator)
        robot = XArmRobot(host, **robot_options)
        try:
            yield emulator, robot
        finally:
            robot.close()


def wait(motion, timeout: float = 10.0):
    """Wait for a Motion to end (wall time)."""
    deadline = time.monotonic() + timeout
    while motion.running:
        assert time.monotonic() < deadline, f"motion still running after {timeout} s: {motion}"
        time.sleep(0.005)
    return motion


def wait_until(condition: Callable[[], bool], timeout: float = 5.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"{what} not reached after {timeout} s"
        time.sleep(0.005)


def servo_targets(emulator: XArmEmulator) -> tuple[np.ndarray, np.ndarray]:
    """Arrival times (s) and positions (mm) of the servo commands the controller received."""
    commands = list(emulator.controller.servo_commands)
    if not commands:
        return np.empty(0), np.empty((0, 3))
    return np.array([t for t, _ in commands]), np.array([p for _, p in commands])


def spy_register(emulator: XArmEmulator, register: int, before: Callable[[bytes], None]) -> None:
    """Call `before(payload)` ahead of the controller's own handling of `register` (on this emulator only)."""
    original = emulator.controller.handlers[register]
    handlers = dict(emulator.controller.handlers)
    handlers[register] = lambda controller, payload, now: (before(payload), original(controller, payload, now))[1]
    emulator.controller.handlers = handlers


# How far above the speed limit a stream at the limit may read in `peak_speed`: a path is accepted up to
# 1.05 times the limit, and five 100 Hz periods execute seven or eight of the 150 Hz targets (7.5 on
# average): 1.12 at most, measured up to 1.14 (the MuJoCo arm's own overshoot); a jump to a far target, the
# fault this bounds, reads metres a second.
STREAM_PEAK = 1.2


def peak_speed(emulator: XArmEmulator, since: float, periods: int = 5, commanded: bool = True) -> float:
    """The fastest the emulated TCP went since `since` (m/s), averaged over `periods` control periods: the
    controller's commanded pose, or with `commanded` False the simulated arm following it. The emulated
    controller steps at 100 Hz while servo targets come at 150 Hz, so a period executes one, two or (a late
    thread) three targets: one period's speed reads 0.7 to 2 times the stream's, five periods' within about
    10 %; a jump to a far target is metres a second either way."""
    speeds = np.array([v for _, v in emulator.physics.speeds(since, commanded)])
    if len(speeds) < periods:
        return float(speeds.max(initial=0.0))
    return float(np.convolve(speeds, np.ones(periods) / periods, mode="valid").max())


STARVED = "a starved host"   # what the emulator logs when it fell behind real time (drivers/xarm/emulator)
TRIES = 3


def in_real_time(attempt: Callable[[list[str]], object], tries: int = TRIES):
    """Run `attempt(starved)` until its assertions pass, again only while it failed with the emulator
    starved (what it adds to `starved` before asserting: `XArmEmulator.starved()`, or the STARVED lines an
    emulator process logged): a controller that fell behind real time is no real-time controller, and a
    driver's reaction to it says nothing about the driver. A failure in real time fails at once."""
    starvations = []
    for _ in range(tries):
        starved: list[str] = []
        try:
            return attempt(starved)
        except AssertionError as exc:
            if not starved:
                raise
            starvations.append(starved[:3])
            failure = str(exc)[-1500:]
    pytest.fail(f"the host starved the emulated controller in all {tries} attempts ({starvations}); the last "
                f"one failed with: {failure}")
