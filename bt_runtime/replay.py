"""Reading a flight-recorder log back: the timeline, and the tree's state at a given tick."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import UserError
from .render import ascii_tree
from .termtext import printable


@dataclass
class RunLog:
    tree: str
    nodes: list[dict[str, Any]]
    blackboard: dict[str, Any]
    events: list[dict[str, Any]]
    end: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def last_tick(self) -> int:
        return self.events[-1]["tick"] if self.events else 0


def read_log(path: str | Path) -> RunLog:
    """Parse a log (JSON Lines, or the /bt/events of an MCAP recording); a truncated last line (a crash
    mid-write) is a warning, anything else a UserError."""
    try:
        if Path(path).suffix == ".mcap":
            from .mcap_recorder import read_events  # mcap only for recordings

            lines = read_events(path)
        else:
            lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise UserError(f"{path}: cannot read log: {exc}") from None
    records, warnings = [], []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            if number == len(lines):
                warnings.append(f"{path}:{number}: last line is incomplete (the run was cut off); ignored")
                continue
            raise UserError(f"{path}:{number}: not a flight-recorder record") from None
    if not records or records[0].get("ev") != "start":
        raise UserError(f"{path}:1: not a flight-recorder log (no start record)")
    start = records[0]
    end = next((r for r in records if r.get("ev") == "end"), None)
    if end is None:
        warnings.append(f"{path}: no end record: the run did not finish cleanly")
    events = [r for r in records[1:] if r.get("ev") in ("status", "feedback", "bb")]
    return RunLog(start.get("tree", ""), start["nodes"], start.get("blackboard", {}), events, end, warnings)


def state_at(log: RunLog, tick: int) -> tuple[dict[int, str], dict[int, str], dict[str, Any]]:
    """Statuses, feedback and blackboard after `tick`."""
    status: dict[int, str] = {}
    feedback: dict[int, str] = {}
    board = dict(log.blackboard)
    for ev in log.events:
        if ev["tick"] > tick:
            break
        kind = ev["ev"]
        if kind == "status":
            status[ev["node"]] = ev["to"]
        elif kind == "feedback":
            feedback[ev["node"]] = ev["message"]
        else:
            board[ev["key"]] = ev["value"]
    return status, feedback, board


def timeline(log: RunLog) -> str:
    """One line per event: time, tick, node path or key, what happened."""
    lines = []
    for ev in log.events:
        head = f"{ev['t']:9.3f}s  #{ev['tick']:<6}"
        if ev["ev"] == "status":
            lines.append(f"{head} {printable(log.nodes[ev['node']]['path'])}: {ev['from']} -> {ev['to']}")
        elif ev["ev"] == "feedback":
            lines.append(f"{head} {printable(log.nodes[ev['node']]['path'])}: \"{printable(ev['message'])}\"")
        else:
            lines.append(f"{head} blackboard {printable(ev['key'])} = {json.dumps(ev['value'])}")
    if log.end:
        lines.append(f"{log.end['t']:9.3f}s  #{log.end['tick']:<6} end: {log.end['status']}")
    return "\n".join(lines)


def state_text(log: RunLog, tick: int, colour: bool = False) -> str:
    status, feedback, board = state_at(log, tick)
    out = [f"{printable(log.tree)} at tick {tick}:", ascii_tree(log.nodes, status, feedback, colour), "blackboard:"]
    out += [f"  {printable(k)} = {json.dumps(v)}" for k, v in sorted(board.items())] or ["  (empty)"]
    return "\n".join(out)
