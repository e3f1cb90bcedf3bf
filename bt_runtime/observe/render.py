"""Drawing a tree from its node table (`recorder.node_table`): unicode text, Graphviz dot, JSON."""

from __future__ import annotations

import json
from typing import Any

from ..util.termtext import printable

SYMBOLS = {"SUCCESS": "✓", "FAILURE": "✕", "RUNNING": "●", "INVALID": "-"}
COLOURS = {"SUCCESS": "\033[32m", "FAILURE": "\033[31m", "RUNNING": "\033[33m", "INVALID": "\033[2m"}
RESET = "\033[0m"


def _label(node: dict[str, Any]) -> str:
    kind, name = printable(node["type"]), printable(node["name"])
    label = kind if name == kind else f'{kind} "{name}"'
    params = {k: v for k, v in (node.get("params") or {}).items() if k != "name"}
    if params:
        label += " " + ", ".join(f"{k}={json.dumps(v)}" for k, v in params.items())
    return label


def ascii_tree(table: list[dict[str, Any]], status: dict[int, str] | None = None,
               feedback: dict[int, str] | None = None, colour: bool = False) -> str:
    """A unicode tree, one node a line; with `status` each line shows the node's status and feedback."""
    children: dict[int | None, list[int]] = {}
    for node in table:
        children.setdefault(node["parent"], []).append(node["id"])
    lines: list[str] = []

    def walk(index: int, prefix: str, last: bool, top: bool) -> None:
        node = table[index]
        branch = "" if top else ("└── " if last else "├── ")
        text = _label(node)
        if "role" in node:
            text = f"[{printable(str(node['role']))}] {text}"
        if status is not None:
            st = status.get(index, "INVALID")
            mark = SYMBOLS.get(st, "?")
            text = f"{mark} {text}"
            if colour:
                text = f"{COLOURS.get(st, '')}{text}{RESET}"
            message = (feedback or {}).get(index)
            if message:
                text += f"  -- {printable(message)}"
        lines.append(prefix + branch + text)
        kids = children.get(index, [])
        for i, kid in enumerate(kids):
            walk(kid, prefix + ("" if top else ("    " if last else "│   ")), i == len(kids) - 1, False)

    for root in children.get(None, []):
        walk(root, "", True, True)
    return "\n".join(lines)


def dot(table: list[dict[str, Any]], title: str = "tree") -> str:
    """Graphviz source of the tree."""
    out = [f"digraph {json.dumps(title)} {{", '  node [shape=box, fontname="Helvetica"];']
    for node in table:
        out.append(f"  n{node['id']} [label={json.dumps(_label(node))}];")
        if node["parent"] is not None:
            edge = f" [label={json.dumps(str(node['role']))}]" if "role" in node else ""
            out.append(f"  n{node['parent']} -> n{node['id']}{edge};")
    out.append("}")
    return "\n".join(out)


def as_json(table: list[dict[str, Any]], name: str) -> str:
    return json.dumps({"tree": name, "nodes": table}, indent=2)
