"""Tree status snapshots: what a monitor needs to draw a running py_trees tree.

A runner observer (`start(tree, context)`, `tick(tree, tick_count, now)`, `stop(tree, status)`) builds a
`status` message (bt_runtime.bus.messages) after every tick in which something changed: a node's status or
feedback, or a blackboard entry. Nodes are numbered in pre-order; their static part (id, parent, path,
type, name, location, params, ports) is encoded once at start and spliced into every snapshot, so that encoding a snapshot
costs only the per-node status list (a 100-node tree encodes in well under 200 us). A keep-alive snapshot
goes out at least every `keepalive` seconds so that the tick statistics stay fresh.
"""

from __future__ import annotations

import json
import os
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import py_trees

from ..bus import messages
from .recorder import describe

_State = tuple[tuple[str, ...], tuple[str, ...]]  # the nodes' statuses and feedback messages, in pre-order

MAX_ENTRY_CHARS = 2000  # a blackboard value longer than this (as JSON) is shown as a summary


def _entry_json(value: Any) -> str:
    text = messages.dumps(value)
    if len(text) <= MAX_ENTRY_CHARS:
        return text
    shape = getattr(value, "shape", None)
    summary = f"<{type(value).__name__}{' shape ' + str(tuple(shape)) if shape is not None else ''}, " \
              f"{len(text)} chars as JSON>"
    return json.dumps(summary)


class TickStats:
    """Tick count, rate over the last `window` ticks (runner clock) and tick durations (wall clock)."""

    def __init__(self, window: int = 50):
        self.ticks = 0
        self._times: deque[float] = deque(maxlen=window)
        self._durations: deque[float] = deque(maxlen=window)
        self.max_ms = 0.0
        self._started: float | None = None

    @property
    def last_time(self) -> float:
        return self._times[-1] if self._times else 0.0

    def begin(self) -> None:
        self._started = time.perf_counter()

    def end(self, now: float) -> None:
        self.ticks += 1
        self._times.append(now)
        if self._started is not None:
            ms = (time.perf_counter() - self._started) * 1e3
            self._durations.append(ms)
            self.max_ms = max(self.max_ms, ms)
            self._started = None

    def as_dict(self) -> dict[str, float | int]:
        span = self._times[-1] - self._times[0] if len(self._times) > 1 else 0.0
        durations = self._durations
        return {"ticks": self.ticks,
                "rate_hz": round((len(self._times) - 1) / span, 2) if span > 0 else 0.0,
                "last_ms": round(durations[-1], 3) if durations else 0.0,
                "mean_ms": round(sum(durations) / len(durations), 3) if durations else 0.0,
                "max_ms": round(self.max_ms, 3)}


class StatusTracker:
    """Runner observer that turns ticks into snapshots and hands the encoded ones to `emit(payload)`."""

    def __init__(self, tree_name: str, emit: Callable[[bytes], None], keepalive: float = 1.0):
        self.tree_name = tree_name
        self.emit = emit
        self.keepalive = keepalive
        self.latest: bytes | None = None
        self.seq = 0
        self._nodes: list[py_trees.behaviour.Behaviour] = []
        self._head = ""
        self._last: _State | None = None
        self._last_emit = 0.0
        self._board = None
        self._entries: dict[str, str] = {}
        self._board_json = "{}"
        self._board_dirty = False
        self.stats = TickStats()

    # -- observer interface -------------------------------------------------------------------------
    def start(self, tree: py_trees.trees.BehaviourTree, context: Any = None) -> None:
        self._describe(tree)
        self.stats = TickStats()
        tree.add_pre_tick_handler(self._pre_tick)
        self._board = getattr(tree, "blackboard", None)
        self._entries = {}
        if self._board is not None:
            self._entries = {key: _entry_json(value) for key, value in self._board.items()}
            self._board.subscribe(self._on_write)
        self._board_dirty = True
        self._last = None
        self._publish(0, 0.0, done=False)

    def tick(self, tree: py_trees.trees.BehaviourTree, tick_count: int, now: float) -> None:
        self.stats.end(now)
        state = self._state()
        if state != self._last or self._board_dirty or time.monotonic() - self._last_emit >= self.keepalive:
            self._publish(tick_count, now, done=False, state=state)

    def tree_changed(self, tree: py_trees.trees.BehaviourTree) -> None:
        """The tree's nodes changed while it runs (a subtree reloaded): described again, as a new run."""
        self._describe(tree)
        self._publish(self.stats.ticks, self.stats.last_time, done=False)

    def stop(self, tree: py_trees.trees.BehaviourTree, status: py_trees.common.Status) -> None:
        if self._pre_tick in tree.pre_tick_handlers:
            tree.pre_tick_handlers.remove(self._pre_tick)
        if self._board is not None:
            self._board.unsubscribe(self._on_write)
        self._publish(self.stats.ticks, self.stats.last_time, done=True)

    # -- snapshots ----------------------------------------------------------------------------------
    def _describe(self, tree: py_trees.trees.BehaviourTree) -> None:
        self._nodes, table = describe(tree.root, params=True)
        run = f"{os.getpid()}-{time.time_ns()}"  # tells a monitor that seq numbers started again
        self._head = (f'{{"v":{messages.VERSION},"kind":"status","tree":{json.dumps(self.tree_name)},'
                      f'"run":"{run}","nodes":{messages.dumps(table)}')
        self.seq = 0
        self._last = None

    def _pre_tick(self, tree: py_trees.trees.BehaviourTree) -> None:
        self.stats.begin()

    def _on_write(self, key: str, value: Any) -> None:
        self._entries[key] = _entry_json(value)
        self._board_dirty = True

    def _state(self) -> _State:
        return (tuple(node.status.value for node in self._nodes),
                tuple(node.feedback_message for node in self._nodes))

    def snapshot(self, tick_count: int, now: float, done: bool = False, state: _State | None = None) -> bytes:
        """The encoded snapshot of the tree as it is now."""
        statuses, feedback = state or self._state()
        if self._board_dirty:
            if self._board is not None:  # drop entries unset since (Blackboard.unset does not notify)
                live = {key for key, _ in self._board.items()}
                self._entries = {k: v for k, v in self._entries.items() if k in live}
            self._board_json = "{" + ",".join(f"{json.dumps(k)}:{v}" for k, v in self._entries.items()) + "}"
        notes = {str(i): text for i, text in enumerate(feedback) if text}
        return (f'{self._head},"seq":{self.seq},"tick":{tick_count},"time":{float(now)!r},'
                f'"root":"{statuses[0]}","done":{"true" if done else "false"},'
                f'"status":{json.dumps(statuses)},"feedback":{messages.dumps(notes)},'
                f'"blackboard":{self._board_json},"stats":{json.dumps(self.stats.as_dict())}}}').encode()

    def _publish(self, tick_count: int, now: float, done: bool, state: _State | None = None) -> None:
        state = state or self._state()
        self.latest = self.snapshot(tick_count, now, done, state)
        self._board_dirty = False
        self._last = state
        self._last_emit = time.monotonic()
        self.seq += 1
        self.emit(self.latest)


class StatusPublisher(StatusTracker):
    """Publishes a tree's snapshots on `<prefix>/bt/<tree>/status` and answers queries there with the
    latest one (so a monitor that starts late sees the tree at once). With `close_bus` the bus is closed
    when the run stops."""

    def __init__(self, bus: Any, tree_name: str, keepalive: float = 1.0, close_bus: bool = False):
        self.bus = bus
        self.close_bus = close_bus
        self.key = bus.keys.bt_status(tree_name)
        super().__init__(tree_name, lambda payload: bus.put(self.key, payload), keepalive)
        self._queryable = None

    def start(self, tree: py_trees.trees.BehaviourTree, context: Any = None) -> None:
        if self._queryable is None:
            self._queryable = self.bus.queryable(self.key, lambda _msg: self.latest)
        super().start(tree, context)

    def stop(self, tree: py_trees.trees.BehaviourTree, status: py_trees.common.Status) -> None:
        super().stop(tree, status)
        if self.close_bus:
            self.bus.close()


class StatusRecorder(StatusTracker):
    """The in-memory variant: keeps every snapshot, decoded, in `snapshots` (tests, embedded viewers)."""

    def __init__(self, tree_name: str, keepalive: float = 1.0):
        self.snapshots: list[dict[str, Any]] = []
        super().__init__(tree_name, lambda payload: self.snapshots.append(messages.decode(payload, "status")),
                         keepalive)


def nodes_of(snapshot: dict[str, Any]) -> list[dict[str, Any]]:
    """The nodes of a decoded snapshot with their status, feedback and depth, in pre-order."""
    out = []
    depth: dict[int, int] = {}
    statuses = snapshot["status"]
    feedback = snapshot["feedback"]
    for node in snapshot["nodes"]:
        if not isinstance(node, dict) or not isinstance(node.get("id"), int):
            continue
        index = node["id"]
        parent = node.get("parent")
        depth[index] = depth.get(parent, -1) + 1 if parent is not None else 0
        out.append({**node, "depth": depth[index],
                    "status": statuses[index] if 0 <= index < len(statuses) else "INVALID",
                    "feedback": feedback.get(str(index), "")})
    return out
