"""The runner: ticks a tree at a set rate against a clock until it finishes, a time limit, or a signal.

Whatever ends the run (success, failure, time limit, SIGINT/SIGTERM, an exception), a tree still
running is halted first: every running behaviour's `terminate` runs, so a driver stops the arm before
the process exits. Observers (the flight recorder, the status publisher) see every tick. A service with
an `on_tick()` method is called after every tick, in the ticking thread (the remote robot renews its
lease there, so a stalled tick loop lets the lease expire and the driver stop the arm).
"""

from __future__ import annotations

import signal
import threading
from dataclasses import dataclass
from typing import Protocol

import py_trees
from py_trees.common import Status

from .clock import Clock
from .errors import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK


class Observer(Protocol):
    def start(self, tree: py_trees.trees.BehaviourTree, context) -> None: ...
    def tick(self, tree: py_trees.trees.BehaviourTree, tick_count: int, now: float) -> None: ...
    def stop(self, tree: py_trees.trees.BehaviourTree, status: Status) -> None: ...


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

    def __init__(self, tree: py_trees.trees.BehaviourTree, clock: Clock | None = None, rate: float = 50.0,
                 time_limit: float | None = None, observers=()):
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

    def request_stop(self) -> None:
        """Ask the run to end after the tick in progress (thread- and signal-safe)."""
        self._stop_requested.set()

    def run(self) -> RunResult:
        previous = self._install_signal_handlers()
        root = self.tree.root
        ticks, reason = 0, "finished"
        try:
            # py_trees' one-time set-up before the first tick: nodes load what they need (a Skill its
            # model, trained if need be), so no tick stalls the control loop doing it
            self.tree.setup()
            for obs in self.observers:
                obs.start(self.tree, self.context)
            hooks = [hook for service in self.context.services.values()
                     if callable(hook := getattr(service, "on_tick", None))]
            while True:
                if self._stop_requested.is_set():
                    reason = "interrupted"
                    break
                self.tree.tick()
                for hook in hooks:
                    hook()
                ticks += 1
                now = self.clock.now()
                for obs in self.observers:
                    obs.tick(self.tree, ticks, now)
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
            for obs in self.observers:
                obs.stop(self.tree, status)
            self._restore_signal_handlers(previous)
        return RunResult(status, ticks, self.clock.now(), reason, getattr(self.clock, "overruns", 0))

    def _install_signal_handlers(self):
        if threading.current_thread() is not threading.main_thread():
            return None
        handler = lambda signum, frame: self.request_stop()  # noqa: E731
        return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    @staticmethod
    def _restore_signal_handlers(previous) -> None:
        for sig, old in (previous or {}).items():
            signal.signal(sig, old)

