"""`bt-runtime subtrees FILE...`: the subtrees a tree file offers (its own and its includes'), each with
where it is defined, what it does and its ports, so that a new task can be built from them."""

from __future__ import annotations

import textwrap

from .treefile import Port, SubtreeDef, TreeDoc


def _port(port: Port) -> str:
    given = "required" if port.required else f"default {port.default!r}"
    choices = f", one of {', '.join(map(str, port.choices))}" if port.choices else ""
    return f"{port.name} ({given}{choices}){': ' + port.doc if port.doc else ''}"


def listing(docs: list[TreeDoc], markdown: bool = False) -> str:
    """Every subtree of `docs` once, sorted by name: text (indented) or a markdown table."""
    found: dict[str, SubtreeDef] = {}
    for doc in docs:
        found.update(doc.subtrees)
    rows = [found[name] for name in sorted(found)]
    if markdown:
        lines = ["| subtree | defined at | ports | what it does |", "| --- | --- | --- | --- |"]
        lines += [f"| `{s.name}` | {s.mark} | {'; '.join(map(_port, s.ports.values())) or '-'} | "
                  f"{' '.join(s.description.split())} |" for s in rows]
        return "\n".join(lines)
    out = []
    for s in rows:
        out.append(f"{s.name}  ({s.mark})")
        out += textwrap.wrap(" ".join(s.description.split()), 100, initial_indent="    ", subsequent_indent="    ")
        out += [f"    - {_port(p)}" for p in s.ports.values()] or ["    (no ports)"]
    return "\n".join(out)
