"""A skill whose motion is refused before it moves, in a run with corrections: offered to the person on the
page (phase offered) instead of failing at once. Take over and Done keep the person's part as the correction
and the node ends SUCCESS; Give up, or no take-over within the offer, fails it with the refusal; without
corrections it fails at once, as before."""

from __future__ import annotations

import pytest
from py_trees.common import Status
from test_corrections_stop import TREE as ONE_PICK

from bt_runtime.core.backend import make_backend
from bt_runtime.core.context import Context
from bt_runtime.run.runner import Runner
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree
from drivers.teach.correct import SimCorrections
from skills.demos import load_demos

RATE = 100.0
# the pick's goal under the table: its learned motion leaves the workspace box, refused before anything moves
TREE = ONE_PICK.replace("name: one_pick", "name: refused_pick").replace("[0.40, -0.05, 0.03]", "[0.40, -0.05, -0.10]")


class Person:
    """Answers the offer with `then` (takeover, then Done after `rest` s of the arm theirs; or giveup; or
    None: nothing); records the phases and the skill's feedback."""

    def __init__(self, session, then):
        self.session, self.then, self.phases, self.since = session, then, [], None

    def start(self, tree, context) -> None:
        pass

    def tick(self, tree, ticks, now) -> None:
        s = self.session
        self.phases.append(s.phase)
        if s.phase == "offered" and self.then and s._asked is None:
            s.command({"op": self.then})
        elif s.phase == "correcting":
            self.since = now if self.since is None else self.since
            if now - self.since > 0.5 and s._asked is None:
                s.command({"op": "done"})

    def stop(self, tree, status) -> None:
        pass


def run(tmp_path, then, corrections: bool = True, offer_s: float = 5.0):
    backend = make_backend("sim", {"seed": 11})
    observers = []
    if corrections:
        session = SimCorrections(backend.services["robot"], backend.services["sim"], RATE, out_root=tmp_path,
                                 offer_s=offer_s)
        backend.services["corrections"] = session
        backend.tick_hooks.append(session.after_tick)
        observers.append(Person(session, then))
    try:
        (tmp_path / "refused_pick.yaml").write_text(TREE)
        tree = build_tree(read_tree(tmp_path / "refused_pick.yaml"), {},
                          Context(clock=backend.clock, services=backend.services, seed=11, tick_hooks=backend.tick_hooks))
        runner = Runner(tree, rate=RATE, time_limit=60, observers=observers)
        result = runner.run()
        skill = tree.root.children[1]
        tcp = backend.services["sim"].data.site("tcp").xpos.copy()
    finally:
        backend.close()
    return result, skill.feedback_message, observers[0].phases if observers else [], tcp


def test_without_corrections_a_refused_skill_fails_at_once(tmp_path):
    result, why, _, _ = run(tmp_path, None, corrections=False)
    assert result.status == Status.FAILURE
    assert "workspace box" in why


def test_a_refused_skill_taken_over_keeps_the_persons_part_and_succeeds(tmp_path):
    result, _, phases, tcp = run(tmp_path, "takeover")
    assert result.status == Status.SUCCESS, result
    assert phases.index("offered") < phases.index("correcting")
    kept = sorted(tmp_path.glob("pick/*.csv"))
    assert [f.name for f in kept] == ["pick_correction_000.csv"]
    demo = load_demos(kept[0])[0]
    # the person's part alone: from where the arm rested when the refused motion would have started (high)
    assert demo.y[0, :3] == pytest.approx([0.35, 0.0, 0.30], abs=0.003)
    assert demo.t[-1] >= 0.5


@pytest.mark.parametrize("then, says", [("giveup", "gave up"), (None, "not taken over within 0.5 s")])
def test_a_refused_skill_given_up_or_left_fails_and_nothing_is_kept(tmp_path, then, says):
    result, why, phases, _ = run(tmp_path, then, offer_s=0.5)
    assert result.status == Status.FAILURE
    assert "offered" in phases
    assert says in why and (then == "giveup" or "workspace box" in why)
    assert not list(tmp_path.rglob("*.csv"))
