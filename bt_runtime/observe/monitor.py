"""`bt-runtime monitor`: every tree on the bus, live in the terminal (unicode tree, ANSI colours), each
folded to its share of the terminal's height around the running nodes (bt_runtime.observe.treefold).

`TreeWatcher` collects the latest snapshot of every tree and the pending human requests; the web view
uses it too. `render` is a pure function of what the watcher holds.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

from ..bus import messages
from ..bus.session import BusTimeout
from ..util.termtext import printable, printable_data
from .status import nodes_of
from .treefold import fold

SILENT_AFTER_S = 3.0  # a tree that sent nothing for this long (keep-alives come every second) is marked

_COLOURS = {"RUNNING": "\x1b[33m", "SUCCESS": "\x1b[32m", "FAILURE": "\x1b[31m", "INVALID": "\x1b[90m"}
_ICONS = {"RUNNING": "●", "SUCCESS": "✔", "FAILURE": "✘", "INVALID": "○"}
_RESET, _BOLD, _DIM = "\x1b[0m", "\x1b[1m", "\x1b[2m"


class TreeWatcher:
    """Latest snapshot per tree and pending human requests, from the bus; `on_change(kind, msg)` is called
    (in a bus thread) for every accepted message."""

    def __init__(self, bus: Any, on_change: Callable[[str, dict[str, Any]], None] | None = None):
        self.bus = bus
        self.on_change = on_change
        self.trees: dict[str, dict[str, Any]] = {}
        self.heard: dict[str, float] = {}
        self.requests: dict[str, dict[str, Any]] = {}
        self.lock = threading.Lock()
        self.changed = threading.Event()
        bus.subscribe(bus.keys.all_status, self._on_status, kind="status")
        bus.subscribe(bus.keys.hri_request, self._on_request, kind="hri.request")
        bus.subscribe(bus.keys.hri_response, self._on_response, kind="hri.response")
        try:  # trees already running answer with their latest snapshot
            for snapshot in bus.query(bus.keys.all_status, timeout=0.5, kind="status", every=True):
                self._on_status(snapshot)
        except BusTimeout:
            pass
        try:  # and HRI channels with their pending requests (bt_runtime.hri)
            for reply in bus.query(bus.keys.hri_request, timeout=0.5, kind="reply", every=True):
                for request in reply.get("result") or []:
                    msg = messages.read(messages.dumps(request), bus.keys.hri_request, "hri.request")
                    if msg is not None:
                        self._on_request(msg)
        except BusTimeout:
            pass

    def _on_status(self, msg: dict[str, Any]) -> None:
        with self.lock:
            current = self.trees.get(msg["tree"])
            if current is not None and current.get("run") == msg.get("run") and current["seq"] >= msg["seq"]:
                return  # a late reply to the start-up query, or out of order
            self.trees[msg["tree"]] = msg
            self.heard[msg["tree"]] = time.monotonic()
        self._changed("status", msg)

    def _on_request(self, msg: dict[str, Any]) -> None:
        with self.lock:
            self.requests[msg["id"]] = msg
        self._changed("hri.request", msg)

    def _on_response(self, msg: dict[str, Any]) -> None:
        with self.lock:
            self.requests.pop(msg["id"], None)
        self._changed("hri.response", msg)

    def _changed(self, kind: str, msg: dict[str, Any]) -> None:
        self.changed.set()
        if self.on_change is not None:
            self.on_change(kind, msg)

    def view(self) -> tuple[dict[str, dict[str, Any]], dict[str, float], list[dict[str, Any]]]:
        """Copies of the snapshots, their ages (s) and the pending requests, taken under the lock."""
        with self.lock:
            now = time.monotonic()
            return (dict(self.trees), {t: now - h for t, h in self.heard.items()}, list(self.requests.values()))


def all_done(trees: dict[str, dict[str, Any]]) -> bool:
    """Whether there are trees and every one of them has finished."""
    return bool(trees) and all(s.get("done") for s in trees.values())


def _paint(text: str, status: str, color: bool) -> str:
    return f"{_COLOURS.get(status, '')}{text}{_RESET}" if color else text


def _branches(nodes: list[dict[str, Any]]) -> list[str]:
    """The unicode tree prefix (`├─ `, `│  └─ `, ...) of each node, from the parent links."""
    last_child: dict[Any, int] = {}
    for node in nodes:
        last_child[node["parent"]] = node["id"]
    prefixes: dict[int, str] = {}  # id -> prefix its children continue with
    out = []
    for node in nodes:
        if node["parent"] is None:
            out.append("")
            prefixes[node["id"]] = ""
            continue
        base = prefixes.get(node["parent"], "")
        last = last_child[node["parent"]] == node["id"]
        out.append(base + ("└─ " if last else "├─ "))
        prefixes[node["id"]] = base + ("   " if last else "│  ")
    return out


def render_tree(snapshot: dict[str, Any], color: bool = True, age: float = 0.0, height: int | None = None) -> list[str]:
    """The lines showing one tree: header, nodes with status and feedback, blackboard; within `height`
    lines (when given) the nodes away from the running ones are folded and the blackboard shortened.
    Strings from the bus are shown with their control characters escaped (`termtext.printable`)."""
    snapshot = printable_data(snapshot)
    stats = snapshot.get("stats", {})
    state = "done" if snapshot.get("done") else ("silent" if age > SILENT_AFTER_S else "live")
    header = (f"━━ {snapshot['tree']}  {_paint(snapshot['root'], snapshot['root'], color)}  [{state}]  "
              f"tick {snapshot['tick']}  t={snapshot['time']:.2f} s  {stats.get('rate_hz', 0):g} Hz  "
              f"tick {stats.get('mean_ms', 0):g} ms mean / {stats.get('max_ms', 0):g} ms max")
    lines = [f"{_BOLD}{header}{_RESET}" if color else header]
    nodes = nodes_of(snapshot)
    board = snapshot.get("blackboard", {})
    shown_entries = len(board)
    if height is not None:
        shown_entries = min(len(board), max(2, height // 4))
        board_lines = shown_entries + (1 if shown_entries else 0) + (1 if shown_entries < len(board) else 0)
        nodes = fold(nodes, max(1, height - 1 - board_lines))
    for prefix, node in zip(_branches(nodes), nodes, strict=True):
        if "folded" in node:
            lines.append(prefix + (_DIM + node["summary"] + _RESET if color else node["summary"]))
            continue
        status = node["status"]
        label = f"{_ICONS.get(status, '?')} {node['name']}"
        kind = f" ({node['type']})" if node["type"] != node["name"] else ""
        feedback = f"  — {node['feedback']}" if node["feedback"] and status != "INVALID" else ""
        dim = (_DIM + kind + _RESET) if color else kind
        lines.append(f"{prefix}{_paint(label, status, color)}{dim}  {status}{feedback}")
    if shown_entries:
        lines.append("  blackboard:")
        for key, value in sorted(board.items())[:shown_entries]:
            text = json.dumps(value)
            lines.append(f"    {key} = {text if len(text) <= 100 else text[:97] + '...'}")
    if shown_entries < len(board):
        lines.append(f"    … {len(board) - shown_entries} more entries")
    return lines


def render(trees: dict[str, dict[str, Any]], ages: dict[str, float], requests: list[dict[str, Any]], color: bool = True,
           height: int | None = None) -> str:
    """The whole monitor screen; within `height` lines when given (each tree gets an equal share)."""
    if not trees and not requests:
        return "waiting for trees on the bus..."
    lines: list[str] = []
    share = None if height is None else max(4, (height - len(requests)) // max(1, len(trees)) - 1)
    for name in sorted(trees):
        lines += render_tree(trees[name], color, ages.get(name, 0.0), share)
        lines.append("")
    for request in requests:
        lines.append(f"? human request {printable(request['id'])}: {printable(request['prompt'])}")
    return "\n".join(lines).rstrip() + "\n"


def run_monitor(bus: Any, out: TextIO = sys.stdout, plain: bool | None = None, color: bool | None = None,
                duration: float | None = None, until_done: bool = False, refresh_hz: float = 10.0) -> int:
    """Draw the trees until interrupted, `duration` seconds, or (`until_done`) every tree has finished.

    On a terminal the screen is redrawn in place, folded to the terminal's height; otherwise (or `plain`)
    each change appends a whole frame.
    Returns 0, or 1 when `until_done` ends with a tree that failed or never finished."""
    tty = out.isatty()
    plain = (not tty) if plain is None else plain
    color = (tty and "NO_COLOR" not in os.environ) if color is None else color
    watcher = TreeWatcher(bus)
    watcher.changed.set()
    end = None if duration is None else time.monotonic() + duration
    last_frame = ""
    try:
        while end is None or time.monotonic() < end:
            # wakes at least every second to mark silent trees
            watcher.changed.wait(1.0 if end is None else max(0.0, min(1.0, end - time.monotonic())))
            watcher.changed.clear()
            height = None if plain else shutil.get_terminal_size().lines - 1
            view = watcher.view()  # one view drawn and judged: the last frame drawn is the state ended on
            frame = render(*view, color=color, height=height)
            if frame != last_frame:
                out.write(frame + "\n" if plain else "\x1b[H\x1b[2J" + frame)
                out.flush()
                last_frame = frame
            if until_done and all_done(view[0]):
                break
            time.sleep(1.0 / refresh_hz)
    except KeyboardInterrupt:
        return 0
    if not until_done:
        return 0
    trees = watcher.view()[0]
    return 0 if trees and all(s.get("done") and s["root"] == "SUCCESS" for s in trees.values()) else 1
