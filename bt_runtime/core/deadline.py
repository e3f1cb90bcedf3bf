"""Deadlines that end a tick: a `Timeout` or the run's time limit passes even while a node blocks in its tick.

Running `Timeout`s put their deadline (clock time) in the context's `Deadlines`, the runner its time
limit. While the tree ticks, `TickAlarm` holds a wall-clock timer (SIGALRM: the main thread only) on the
earliest; when it fires mid-tick it raises `TickInterrupted` in the ticking thread, which unwinds what
blocks there (a sleep, a lock or event wait, a Python loop; a call into C when it returns). The runner
then counts the nodes caught mid-tick as running, so that a halt reaches them, and the deadline's owner
acts: a Timeout fails at the next tick, halting its child; the time limit ends the run.

A stepped (simulated) clock stands still during a tick, so there the time left is counted in wall
seconds, and never less than `STEPPED_MIN_S`: a simulated run is interrupted only by a tick that blocks,
not by one that is merely slow, and so repeats exactly for a seed.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from types import FrameType
from typing import Any

from .clock import Clock, WallClock

STEPPED_MIN_S = 1.0   # the least wall time a tick of a simulated run gets before it counts as blocked
STOP_GRACE_S = 0.5    # after SIGINT/SIGTERM, a tick still running is interrupted this much later


class TickInterrupted(BaseException):
    """Raised in the ticking thread when `owner`'s deadline passed mid-tick (a BaseException, so that a
    node's `except Exception` cannot swallow it)."""

    def __init__(self, owner: Any):
        super().__init__(f"a tick ran past the deadline of {owner!r}")
        self.owner = owner


class Deadlines:
    """The clock times by which their owners (running Timeouts, the run) want the tick to have ended."""

    def __init__(self) -> None:
        self._at: dict[int, tuple[Any, float]] = {}
        self.changed: Callable[[], None] = lambda: None  # the runner's alarm re-arms on every change

    def set(self, owner: Any, at: float) -> None:
        self._at[id(owner)] = (owner, at)
        self.changed()

    def clear(self, owner: Any) -> None:
        if self._at.pop(id(owner), None) is not None:
            self.changed()

    def earliest(self) -> tuple[Any, float] | None:
        return min(self._at.values(), key=lambda entry: entry[1], default=None)


class TickAlarm:
    """While entered (around one tick), a wall-clock timer on the earliest deadline. Install with
    `install()` from the main thread; `soon(owner, seconds)` interrupts the tick in progress later."""

    def __init__(self, clock: Clock, deadlines: Deadlines):
        self.clock = clock
        self.deadlines = deadlines
        self._ticking = False
        self._owner: Any = None
        self._fires_at = float("inf")  # time.monotonic() when the armed timer is due
        self._previous: Callable[[int, FrameType | None], Any] | int | None = None  # signal.signal's

    def install(self) -> None:
        self._previous = signal.signal(signal.SIGALRM, self._fire)
        self.deadlines.changed = self._arm

    def uninstall(self) -> None:
        signal.setitimer(signal.ITIMER_REAL, 0)
        self.deadlines.changed = lambda: None
        signal.signal(signal.SIGALRM, self._previous)

    def _arm(self) -> None:
        if not self._ticking:
            return
        earliest = self.deadlines.earliest()
        if earliest is None:
            self._set_timer(None, 0)
            return
        owner, at = earliest
        left = at - self.clock.now()
        if not isinstance(self.clock, WallClock):
            left = max(left, STEPPED_MIN_S)
        self._set_timer(owner, max(left, 1e-4))

    def soon(self, owner: Any, seconds: float) -> None:
        """Interrupt the tick in progress, if any, `seconds` from now in the name of `owner`."""
        if self._ticking:
            self._set_timer(owner, seconds)

    def _set_timer(self, owner: Any, seconds: float) -> None:
        self._owner = owner
        self._fires_at = time.monotonic() + seconds if seconds > 0 else float("inf")
        signal.setitimer(signal.ITIMER_REAL, seconds)

    def _fire(self, signum: int, frame: FrameType | None) -> None:
        # Python runs this handler some bytecodes after the timer went off; a timer re-armed in between
        # (a deadline cleared or set) makes the signal stale, and the new timer is still due
        if self._ticking and time.monotonic() >= self._fires_at:
            self._ticking = False
            raise TickInterrupted(self._owner)

    def __enter__(self) -> TickAlarm:
        self._ticking = True
        self._arm()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._ticking = False
        signal.setitimer(signal.ITIMER_REAL, 0)
