"""The runner: ticks a tree at a set rate against a clock until it finishes, a time limit, or a signal.

Whatever ends the run (success, failure, time limit, SIGINT/SIGTERM, an exception), a tree still
running is halted first, also one whose tick is blocked: the time limit and every running `Timeout`
interrupt a tick that runs past them, and a signal one still running `STOP_GRACE_S` later
(bt_runtime.core.deadline; in the main thread): every running behaviour's `terminate` runs, so a driver stops the arm before
the process exits. Observers (the flight recorder, the status publisher) see every tick, and every one is
stopped, also when another fails. The context's `tick_hooks` (the backend's, registered by what needs
one) are called after every tick, in the ticking thread (the remote robot renews its lease there, so a
stalled tick loop lets the lease expire and the driver stop the arm).

A debugger (bt_runtime.run.debugger), when given, is attached once the tree is set up: it may hold the tree
inside a tick, calling `idle()` every period meanwhile (the hooks run, the observers see the tree, the
clock waits), and may swap parts of the tree between ticks (`between_ticks`), after which
`tree_changed()` tells the observers that describe the tree.

While the tree ticks, the objects the process held when it started (the tree, models, the simulator's
and the bus's Python side) are frozen out of garbage collection (`gc.freeze`): a full collection that
scans them all took 40 to 100 ms of a tick in `make demo`; the run's own garbage is still collected,
and all of it is handed back to the collector when the run ends.
"""

from __future__ import annotations

import gc
import signal
import threading
import time
from collections.abc import Callable, Iterable
from contextlib import nullcontext
from dataclasses import dataclass
from types import FrameType, TracebackType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import py_trees
from py_trees.common import Status

from ..core.clock import Clock, SteppedClock
from ..core.deadline import STOP_GRACE_S, TickAlarm, TickInterrupted
from ..util.errors import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK

if TYPE_CHECKING:
    from ..core.context import Context
    from ..tree.loader import LoadedTree
    from .debugger import Debugger

_Handler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None  # what signal.signal returns


class Observer(Protocol):
    def start(self, tree: LoadedTree, context: Context) -> None: ...
    def tick(self, tree: LoadedTree, tick_count: int, now: float) -> None: ...
    def stop(self, tree: LoadedTree, status: Status) -> None: ...


@runtime_checkable
class TreeWatcher(Protocol):
    """An observer that describes the tree's nodes (the flight log, the recording, the live view,
    Groot2's): told when a debugger swapped a reloaded subtree in, to describe them again."""

    def tree_changed(self, tree: LoadedTree) -> None: ...


@dataclass
class RunResult:
    status: Status
    ticks: int
    time: float
    reason: str  # "finished", "time limit", "interrupted"
    overruns: int = 0

    @property
    def exit_code(self) -> int:
        if self.reason == "interrupted":
            return EXIT_INTERRUPTED
        return EXIT_OK if self.status == Status.SUCCESS else EXIT_FAILURE


class Runner:
    """Ticks `tree` every 1/`rate` seconds of `clock` time (the tree's context clock by default)."""

    def __init__(self, tree: LoadedTree, clock: Clock | None = None, rate: float = 50.0,
                 time_limit: float | None = None, observers: Iterable[Observer] = (),
                 debugger: Debugger | None = None):
        if rate <= 0:
            raise ValueError("rate must be positive")
        self.tree = tree
        self.context = tree.context
        if clock is not None:
            self.context.clock = clock
        self.clock = self.context.clock
        self.period = 1.0 / rate
        self.time_limit = time_limit
        self.observers = list(observers)
        self._stop_requested = threading.Event()
        self._alarm: TickAlarm | None = None
        self.debugger = debugger
        self.ticks = 0
        self._hooks: list[Callable[[], object]] = []  # the services' `on_tick`

    def request_stop(self) -> None:
        """Ask the run to end after the tick in progress (thread- and signal-safe)."""
        self._stop_requested.set()

    def idle(self) -> None:
        """One period without a tick (a debugger holds the tree): the services' hooks run, the observers see
        the tree as it is, the clock waits (and a simulated run not held to wall time sleeps the period: a
        person is waiting). Raises TickInterrupted when a deadline passed (a Timeout's, the time limit) or
        the run must stop, as the alarm interrupts a tick."""
        for hook in self._hooks:
            hook()
        now = self.clock.now()
        for obs in self.observers:
            obs.tick(self.tree, self.ticks, now)
        if self._stop_requested.is_set():
            raise TickInterrupted(self)
        earliest = self.context.deadlines.earliest()
        if earliest is not None and now >= earliest[1]:
            raise TickInterrupted(earliest[0])
        self.clock.wait(self.period)
        if isinstance(self.clock, SteppedClock):
            time.sleep(self.period)

    def tree_changed(self) -> None:
        """The tree's nodes changed (a debugger swapped a subtree in): observers that describe it do again."""
        for obs in self.observers:
            if isinstance(obs, TreeWatcher):
                obs.tree_changed(self.tree)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.request_stop()
        if self._alarm is not None:  # a tick that blocks is cut short
            self._alarm.soon(self, STOP_GRACE_S)

    def _tick(self, alarm: TickAlarm | None) -> bool:
        """One tick, cut short by a deadline that passes during it; False when the run must end."""
        try:
            with alarm or nullcontext():
                self.tree.tick()
        except TickInterrupted as exc:  # an alarm's, or a debugger's holding the tree when the run must end
            _count_as_running(exc.__traceback__)
            if exc.owner is self:
                return False
            exc.owner.expire()  # a Timeout: it fails at the next tick
            self.context.deadlines.clear(exc.owner)  # and its deadline, met, arms no timer then
        return True

    def run(self) -> RunResult:
        previous = self._install_signal_handlers()
        root = self.tree.root
        reason = "finished"
        self.ticks = 0
        deadlines = self.context.deadlines
        if self.time_limit is not None:
            deadlines.set(self, self.time_limit)
        self._alarm = TickAlarm(self.clock, deadlines) if previous is not None else None
        if self._alarm is not None:
            self._alarm.install()
        try:
            # py_trees' one-time set-up before the first tick: nodes load what they need (a Skill its
            # model, trained if need be), so no tick stalls the control loop doing it
            self.tree.setup()
            for obs in self.observers:
                obs.start(self.tree, self.context)
            gc.freeze()
            self._hooks = list(self.context.tick_hooks)
            if self.debugger is not None:
                self.debugger.attach(self)
            while True:
                if self._stop_requested.is_set():
                    reason = "interrupted"
                    break
                cut_short = not self._tick(self._alarm)
                for hook in self._hooks:
                    hook()
                self.ticks += 1
                now = self.clock.now()
                for obs in self.observers:
                    obs.tick(self.tree, self.ticks, now)
                if self.debugger is not None:
                    self.debugger.between_ticks()
                if cut_short:
                    reason = "interrupted" if self._stop_requested.is_set() else "time limit"
                    break
                if root.status != Status.RUNNING:
                    break
                if self.time_limit is not None and now >= self.time_limit:
                    reason = "time limit"
                    break
                self.clock.wait(self.period)
        finally:
            halted = root.status == Status.RUNNING
            if halted:
                root.stop(Status.INVALID)  # halts every running behaviour: drivers stop the arm here
            status = Status.FAILURE if halted else root.status
            if self.debugger is not None:
                self.debugger.detach()
            failed = []
            for obs in self.observers:  # every one, so that one that fails leaves no other file unfinished
                try:
                    obs.stop(self.tree, status)
                except Exception as exc:  # noqa: BLE001 - raised below, after the clean-up
                    failed.append(exc)
            if self._alarm is not None:
                self._alarm.uninstall()
                self._alarm = None
            deadlines.clear(self)
            self._restore_signal_handlers(previous)
            gc.unfreeze()
            if failed:
                raise failed[0]
        return RunResult(status, self.ticks, self.clock.now(), reason, getattr(self.clock, "overruns", 0))

    def _install_signal_handlers(self) -> dict[int, _Handler] | None:
        if threading.current_thread() is not threading.main_thread():
            return None
        return {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}

    @staticmethod
    def _restore_signal_handlers(previous: dict[int, _Handler] | None) -> None:
        for sig, old in (previous or {}).items():
            signal.signal(sig, old)



def _count_as_running(traceback: TracebackType | None) -> None:
    """The nodes whose tick a TickInterrupted unwound count as running (a node caught in its first tick
    is still INVALID), so that halting their ancestors halts them too."""
    while traceback is not None:
        node = traceback.tb_frame.f_locals.get("self")
        if isinstance(node, py_trees.behaviour.Behaviour) and node.status == Status.INVALID:
            node.status = Status.RUNNING
        traceback = traceback.tb_next


def tree_failure(root: py_trees.behaviour.Behaviour) -> str:
    """The feedback of the first failed leaf on the failing path (why the tree says it failed)."""
    node = root
    while getattr(node, "children", None):
        failed = [c for c in node.children if c.status == Status.FAILURE]
        if not failed:
            break
        node = failed[-1]
    return f"{node.name}: {node.feedback_message}" if node.feedback_message else node.name
