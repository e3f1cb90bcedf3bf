"""Reading a flight-recorder log back: the timeline, and the tree's state at a given tick."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeGuard

from ..bus.messages import STATUSES
from ..util.errors import UserError
from ..util.fileio import read_bytes
from ..util.termtext import printable
from .recorder import READ_VERSIONS
from .render import ascii_tree

# The flight-recorder records read at once (a JSONL log, or those in a recording): parsing them takes about
# 11 times their size in memory. `make demo` logs 2.8 KB per second of its run: this is over 12 hours of it
MAX_LOG_BYTES = 128 << 20


@dataclass
class RunLog:
    tree: str
    nodes: list[dict[str, Any]]   # the node table at the start; a `nodes` event replaces it (a reload)
    blackboard: dict[str, Any]
    events: list[dict[str, Any]]
    end: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def last_tick(self) -> int:
        return self.events[-1]["tick"] if self.events else 0

    def nodes_at(self, tick: int) -> list[dict[str, Any]]:
        """The node table in force after `tick` (the last reload's at or before it, else the start's)."""
        table = self.nodes
        for ev in self.events:   # in the log's order: a write during a pause is stamped a tick ahead
            if ev["tick"] <= tick and ev["ev"] == "nodes":
                table = ev["nodes"]
        return table


def read_log(path: str | Path) -> RunLog:
    """Parse a log (JSON Lines, or the /bt/events of an MCAP recording, also one cut off); a truncated last
    line or recording (a crash mid-write) is a warning, anything else a UserError."""
    warnings = []
    try:
        if Path(path).suffix == ".mcap":
            from .mcap_recorder import read_events  # mcap only for recordings

            lines, cut = read_events(path, MAX_LOG_BYTES)
            warnings += [cut] if cut else []
        else:
            data = read_bytes(path, MAX_LOG_BYTES)
            try:
                lines = data.decode("utf-8").splitlines()   # the recorder writes ASCII
            except UnicodeDecodeError as exc:
                bad = data.count(b"\n", 0, exc.start) + 1
                raise UserError(f"{path}:{bad}: not UTF-8 text") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read log: {exc.strerror or exc}") from None
    records, numbers = [], []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
            numbers.append(number)
        except json.JSONDecodeError:
            if number == len(lines):
                warnings.append(f"{path}:{number}: last line is incomplete (the run was cut off); ignored")
                continue
            raise UserError(f"{path}:{number}: not a flight-recorder record") from None
        except RecursionError:
            raise UserError(f"{path}:{number}: not a flight-recorder record (nesting too deep)") from None
    if not records or not isinstance(records[0], dict) or records[0].get("ev") != "start":
        raise UserError(f"{path}:1: not a flight-recorder log (no start record)")
    start = records[0]
    if start.get("version") not in READ_VERSIONS:
        raise UserError(f"{path}:1: flight-log format version {start.get('version')!r}; this runtime reads "
                        f"versions {' and '.join(map(str, READ_VERSIONS))}")
    n_nodes = 0
    for i, record in enumerate(records):
        problem = _record_problem(record, n_nodes, records[i - 1] if i else None)
        if problem:
            raise UserError(f"{path}:{numbers[i]}: {problem}")
        if record.get("ev") in ("start", "nodes"):
            n_nodes = len(record["nodes"])
    end = next((r for r in records if r.get("ev") == "end"), None)
    if end is None:
        warnings.append(f"{path}: no end record: the run did not finish cleanly")
    events = [r for r in records[1:] if r.get("ev") in ("status", "feedback", "bb", "nodes")]
    return RunLog(start.get("tree", ""), start["nodes"], start.get("blackboard", {}), events, end, warnings)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _record_problem(record: Any, n_nodes: int, previous: Any) -> str | None:
    """What is wrong with one record of a log whose tree has `n_nodes` nodes (None: nothing)."""
    if not isinstance(record, dict):
        return f"not a flight-recorder record (a JSON {'null' if record is None else type(record).__name__})"
    kind = record.get("ev")
    if kind == "start":
        if previous is not None:
            return "a second start record"
        if not _node_table(record.get("nodes")):
            return "the start record's nodes are not a node table (id, parent, path, type, name)"
        return None if isinstance(record.get("blackboard", {}), dict) else "the start record's blackboard is not a mapping"
    if kind not in ("status", "feedback", "bb", "end", "nodes"):
        return None  # a kind of a newer recorder: ignored
    tick, t = record.get("tick"), record.get("t")
    if not (isinstance(tick, int) and not isinstance(tick, bool) and tick >= 0 and _is_number(t)):
        return f"a {kind} record needs a tick (an integer) and a time t (a number)"
    # a blackboard write during the halt is stamped with the next tick, the halt's status changes with the last
    if isinstance(previous, dict) and isinstance(previous.get("tick"), int) and tick < previous["tick"] - 1:
        return f"tick {tick} after tick {previous['tick']}: the records are out of order"
    if kind in ("status", "feedback"):
        node = record.get("node")
        if not (isinstance(node, int) and not isinstance(node, bool) and 0 <= node < n_nodes):
            return f"node {node!r} is not one of the tree's {n_nodes} nodes"
    if kind == "status" and not (record.get("from") in STATUSES and record.get("to") in STATUSES):
        return f"a status change must be between {', '.join(STATUSES)}"
    if kind == "feedback" and not isinstance(record.get("message"), str):
        return "a feedback message must be a string"
    if kind == "bb" and not isinstance(record.get("key"), str):
        return "a blackboard key must be a string"
    if kind == "end" and record.get("status") not in STATUSES:
        return f"the end status must be one of {', '.join(STATUSES)}"
    if kind == "nodes":
        nodes, status, feedback = record.get("nodes"), record.get("status"), record.get("feedback")
        if not _node_table(nodes):
            return "a nodes record's nodes are not a node table (id, parent, path, type, name)"
        if not (isinstance(status, list) and len(status) == len(nodes) and all(s in STATUSES for s in status)):
            return f"a nodes record needs a status ({', '.join(STATUSES)}) for each of its {len(nodes)} nodes"
        if not (isinstance(feedback, list) and len(feedback) == len(nodes) and all(isinstance(f, str) for f in feedback)):
            return f"a nodes record needs a feedback message (a string) for each of its {len(nodes)} nodes"
    return None


def _node_table(nodes: Any) -> TypeGuard[list[dict[str, Any]]]:
    """Whether `nodes` is a node table: ids in order, each parent an earlier node, path, type and name."""
    return isinstance(nodes, list) and all(
        isinstance(n, dict) and n.get("id") == i and (n.get("parent") is None or (
            isinstance(n.get("parent"), int) and 0 <= n["parent"] < i))
        and all(isinstance(n.get(k), str) for k in ("path", "type", "name")) for i, n in enumerate(nodes))


def state_at(log: RunLog, tick: int) -> tuple[dict[int, str], dict[int, str], dict[str, Any]]:
    """Statuses, feedback and blackboard after `tick`."""
    status: dict[int, str] = {}
    feedback: dict[int, str] = {}
    board = dict(log.blackboard)
    for ev in log.events:
        if ev["tick"] > tick:
            continue   # the records may run a tick ahead (a blackboard write during a halt or a pause)
        kind = ev["ev"]
        if kind == "status":
            status[ev["node"]] = ev["to"]
        elif kind == "feedback":
            feedback[ev["node"]] = ev["message"]
        elif kind == "nodes":   # a reload: the new table's nodes as they stood
            status = {i: s for i, s in enumerate(ev["status"]) if s != "INVALID"}
            feedback = {i: f for i, f in enumerate(ev["feedback"]) if f}
        else:
            board[ev["key"]] = ev["value"]
    return status, feedback, board


def timeline(log: RunLog) -> str:
    """One line per event: time, tick, node path or key, what happened."""
    lines = []
    nodes = log.nodes
    for ev in log.events:
        head = f"{ev['t']:9.3f}s  #{ev['tick']:<6}"
        if ev["ev"] == "status":
            lines.append(f"{head} {printable(nodes[ev['node']]['path'])}: {ev['from']} -> {ev['to']}")
        elif ev["ev"] == "feedback":
            lines.append(f"{head} {printable(nodes[ev['node']]['path'])}: \"{printable(ev['message'])}\"")
        elif ev["ev"] == "nodes":
            nodes = ev["nodes"]
            lines.append(f"{head} a subtree reloaded: the tree has {len(nodes)} nodes")
        else:
            lines.append(f"{head} blackboard {printable(ev['key'])} = {json.dumps(ev['value'])}")
    if log.end:
        lines.append(f"{log.end['t']:9.3f}s  #{log.end['tick']:<6} end: {log.end['status']}")
    return "\n".join(lines)


def state_text(log: RunLog, tick: int, colour: bool = False) -> str:
    status, feedback, board = state_at(log, tick)
    out = [f"{printable(log.tree)} at tick {tick}:", ascii_tree(log.nodes_at(tick), status, feedback, colour),
           "blackboard:"]
    out += [f"  {printable(k)} = {json.dumps(v)}" for k, v in sorted(board.items())] or ["  (empty)"]
    return "\n".join(out)
