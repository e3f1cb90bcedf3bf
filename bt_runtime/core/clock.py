"""Clocks the runner ticks against: wall time for the real arm, stepped time for a simulator."""

from __future__ import annotations

import time
from collections.abc import Callable


class Clock:
    """`now()` in seconds since the run started; `wait(period)` ends one tick period. `realtime`: time
    goes on while a tick computes (a node must not hold the tick long), as opposed to stepped time."""

    realtime = True

    def now(self) -> float:
        raise NotImplementedError

    def wait(self, period: float) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Let go of what the clock holds (nothing here; a SteppedClock's steppers)."""


class WallClock(Clock):
    """Real time: `wait` sleeps to hold the period and counts the ticks that overran it."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()
        self._deadline: float | None = None
        self.overruns = 0

    def now(self) -> float:
        return time.monotonic() - self._t0

    def wait(self, period: float) -> None:
        now = time.monotonic()
        if self._deadline is None:
            self._deadline = now
        self._deadline += period
        if now > self._deadline:
            self.overruns += 1
            self._deadline = now  # do not try to catch up with a burst of ticks
            return
        time.sleep(self._deadline - now)


class SteppedClock(Clock):
    """Simulated time: `wait(period)` advances every registered stepper by `period`, then the time.

    A simulator registers `stepper(dt)` with `add_stepper`; the tree, the physics and time then move in
    lock-step and a run repeats exactly for a seed, faster than real time.
    """

    realtime = False

    def __init__(self) -> None:
        self._t = 0.0
        self._steppers: list[Callable[[float], None]] = []

    def add_stepper(self, stepper: Callable[[float], None]) -> None:
        self._steppers.append(stepper)

    def close(self) -> None:
        """Drop the steppers (their backend is closed). A stepper that reads this clock (the simulated
        person does, through its HRI channel) makes a reference cycle that kept a closed cell, MuJoCo's
        model and data with it, until a full garbage collection: the soak's memory grew by them."""
        self._steppers.clear()

    def now(self) -> float:
        return self._t

    def wait(self, period: float) -> None:
        for stepper in self._steppers:
            stepper(period)
        self._t += period


class PacedClock(Clock):
    """A stepped clock held to wall time: `wait` advances the simulation by the period, then sleeps the
    rest of it, so a person watching a simulated run sees it at the speed of the real arm."""

    def __init__(self, stepped: SteppedClock):
        self.stepped = stepped
        self._wall = WallClock()

    @property
    def overruns(self) -> int:
        return self._wall.overruns

    def now(self) -> float:
        return self.stepped.now()

    def wait(self, period: float) -> None:
        self.stepped.wait(period)
        self._wall.wait(period)
