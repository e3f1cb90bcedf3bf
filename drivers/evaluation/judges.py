"""The judge of a task run: the predicates of the tree's `expect:` section (`predicates`), grouped by
subtask, watched every tick and ruled on at the end. A tree without `expect:` has no predicates: its
verdict is its root's result alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .predicates import Predicate, build


@dataclass
class Verdict:
    subtasks: dict[str, list[bool]]   # subtask -> outcomes (one per predicate, or per item of an `each`)
    causes: list[str]


class Judge:
    """Watches a run (`tick`) and rules on it (`verdict`) by `expectations` (a TreeDoc's `expect`, or None),
    their references resolved against `board`, predicates reading the backend's `services` where they need
    one; UserError for an unknown predicate or a bad argument."""

    def __init__(self, cell, expectations, board: dict[str, Any], services: dict | None = None):
        self.checks: list[tuple[str, Predicate]] = [
            (e.subtask, p) for e in expectations or () for p in build(e, cell, board, services)]

    def tick(self, now: float, running: frozenset[str] = frozenset()) -> None:
        """Every tick; `running`: the learned skills running now (what a check such as `shaken ... like`
        measures during)."""
        for _, check in self.checks:
            check.running = running
            check.tick(now)

    def verdict(self, tree_ok: bool) -> Verdict:
        subtasks: dict[str, list[bool]] = {}
        causes = []
        for subtask, check in self.checks:
            ok, cause = check.result()
            subtasks.setdefault(subtask, []).append(bool(ok))
            if not ok:
                causes.append(f"{subtask}: {cause}")
        return Verdict(subtasks, causes)
