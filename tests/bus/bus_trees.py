"""Wide trees for the web view's tests and bench/webview.py: groups of a Fallback whose first try fails
(normal routing) and whose second succeeds, the last group's second branch running."""

from __future__ import annotations

from pathlib import Path

from bt_runtime import load_tree


def wide_tree_yaml(groups: int, leaves: int) -> str:
    """A memory Sequence over `groups` Fallbacks of (try: a failing check, do: `leaves` Successes); the last
    `do` ends with a `Wait` on `{hold}` (1000 s). (4 + leaves) * groups + 1 nodes."""
    fails = "{CheckBlackboard: {key: flag, equals: false}}"
    rows = []
    for g in range(groups):
        work = ["Success"] * leaves
        if g == groups - 1:
            work[-1] = '{Wait: {name: "hold on", seconds: "{hold}"}}'
        rows.append(f"      - Fallback: {{name: group {g}, children: ["
                    f"{{Sequence: {{name: try {g}, children: [{fails}]}}}}, "
                    f"{{Sequence: {{name: do {g}, children: [{', '.join(work)}]}}}}]}}")
    return ("version: 1\nname: wide\nblackboard: {flag: true, hold: 1000, target: [0.3, -0.1, 0.25]}\nroot:\n"
            "  Sequence:\n    name: job\n    children:\n" + "\n".join(rows) + "\n")


def wide_tree(tmp: Path, groups: int, leaves: int):
    """The loaded tree of `wide_tree_yaml`."""
    path = tmp / "wide.yaml"
    path.write_text(wide_tree_yaml(groups, leaves))
    return load_tree(path)
