"""Folding a tree to a number of lines: the active path and the nodes nearest to it stay, the rest is
folded into one summary line per run of hidden siblings (`… 12 nodes: 9 ✔ 3 ○`).

The kept nodes are the root, every running node with its ancestors, then the children of those,
the running nodes' first and the root's last, breadth-first, so that the kept set is connected and every kept node's parent
is kept. Without a running node (not started, or finished) the root stands in for it.
"""

from __future__ import annotations

from collections import Counter, deque
from typing import Any

Node = dict[str, Any]  # a status snapshot's node: id, parent, status (and depth)

FOLD_ICONS = {"RUNNING": "●", "SUCCESS": "✔", "FAILURE": "✘", "INVALID": "○"}


def fold(nodes: list[Node], lines: int) -> list[Node]:
    """The nodes (pre-order dicts with id, parent, status) to show in at most `lines` lines (when the
    active path alone is longer, it is shown whole), with fold lines: dicts with `folded` (the count),
    `summary`, an id of their own and the parent they stand under."""
    if len(nodes) <= lines:
        return nodes
    low, high = 1, lines  # the most nodes kept whose folded drawing fits
    best = _drawing(nodes, _kept(nodes, 1))
    while low <= high:
        middle = (low + high) // 2
        drawing = _drawing(nodes, _kept(nodes, middle))
        if len(drawing) <= lines:
            best, low = drawing, middle + 1
        else:
            high = middle - 1
    return best


def _kept(nodes: list[Node], budget: int) -> set[Any]:
    by_id = {n["id"]: n for n in nodes}
    children: dict[Any, list[Any]] = {}
    for n in nodes:
        children.setdefault(n["parent"], []).append(n["id"])
    running = [n["id"] for n in nodes if n["status"] == "RUNNING"] or [nodes[0]["id"]]
    path: list[Any] = []  # the active path, from the running nodes up, so that their near nodes come first
    for node_id in reversed(running):  # pre-order reversed: the deepest first
        while node_id is not None and node_id not in path:
            path.append(node_id)
            node_id = by_id[node_id]["parent"]
    kept = set(path)
    queue = deque(path)
    seen = set(kept)
    while queue and len(kept) < budget:  # the nearest nodes, breadth-first from the active path
        node_id = queue.popleft()
        for near in children.get(node_id, []):
            if near not in seen:
                seen.add(near)
                kept.add(near)
                queue.append(near)
                if len(kept) >= budget:
                    break
    return kept


def _drawing(nodes: list[Node], kept: set[Any]) -> list[Node]:
    """The kept nodes in pre-order, each run of hidden siblings (with their subtrees) as one fold line."""
    hidden_under: dict[Any, Counter[str]] = {}  # the id of a hidden subtree's top -> the statuses in it
    top_of: dict[Any, Any] = {}
    out: list[Node] = []
    for n in nodes:
        if n["id"] in kept:
            out.append(n)
            continue
        top = top_of.get(n["parent"], n["id"]) if n["parent"] not in kept else n["id"]
        top_of[n["id"]] = top
        if top == n["id"]:  # a hidden child of a kept node: joins the fold line just before it, if any
            last = out[-1] if out else None
            if last is not None and "folded" in last and last["parent"] == n["parent"]:
                hidden_under[n["id"]] = last["statuses"]
            else:
                line: Node = {"id": ("fold", n["id"]), "parent": n["parent"], "folded": 0, "statuses": Counter(),
                        "status": "INVALID", "depth": n.get("depth", 0)}
                out.append(line)
                hidden_under[n["id"]] = line["statuses"]
        hidden_under[top][n["status"]] += 1
    for line in out:
        if "folded" in line:
            line["folded"] = sum(line["statuses"].values())
            line["summary"] = (f"… {line['folded']} node{'s' if line['folded'] != 1 else ''}: " + " ".join(
                f"{count} {FOLD_ICONS.get(status, '?')}" for status, count in sorted(line["statuses"].items())))
    return out
