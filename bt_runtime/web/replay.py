"""A flight-recorder log (bt_runtime.observe.replay.RunLog) as the status snapshots the web view scrubs."""

from __future__ import annotations

from itertools import groupby
from typing import Any

from ..bus import messages

_STATIC = ("id", "parent", "path", "type", "name", "location", "params", "ports")


def _table(nodes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: node.get(k) for k in _STATIC} for node in nodes]


def snapshots_from_log(log: Any) -> list[dict[str, Any]]:
    """One `status` message for the start, one per tick that changed something, one for the end. After a
    reload (a `nodes` event) the snapshots carry the new table under a new run id, as the live view does."""
    nodes = _table(log.nodes)
    status = ["INVALID"] * len(nodes)
    feedback: dict[str, str] = {}
    board = dict(log.blackboard)
    run = f"replay-{log.tree}"
    reloads = 0
    out: list[dict[str, Any]] = []

    def snapshot(tick: int, t: float, done: bool = False) -> None:
        out.append(messages.message(
            "status", tree=log.tree or "replay", run=run, seq=len(out), tick=tick, time=float(t),
            root=status[0] if status else "INVALID", done=done, nodes=nodes, status=list(status),
            feedback=dict(feedback), blackboard=dict(board), stats={"ticks": tick}))

    snapshot(0, log.events[0]["t"] if log.events else 0.0)
    for tick, events in groupby(log.events, key=lambda ev: ev["tick"]):
        t = 0.0
        for ev in events:
            t = ev["t"]
            if ev["ev"] == "status":
                status[ev["node"]] = ev["to"]
            elif ev["ev"] == "feedback":
                if ev["message"]:
                    feedback[str(ev["node"])] = ev["message"]
                else:
                    feedback.pop(str(ev["node"]), None)
            elif ev["ev"] == "nodes":
                reloads += 1
                nodes, status, run = _table(ev["nodes"]), list(ev["status"]), f"replay-{log.tree}-{reloads}"
                feedback = {str(i): f for i, f in enumerate(ev["feedback"]) if f}
            else:
                board[ev["key"]] = ev["value"]
        snapshot(tick, t)
    if log.end:
        if status and log.end.get("status") in messages.STATUSES:
            status[0] = log.end["status"]
        snapshot(log.end["tick"], log.end["t"], done=True)
    return out
