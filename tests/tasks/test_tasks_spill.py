"""A pour that spills is seen by the robot (NothingSpilt, the wrist camera) and fails naming the spilt and
poured volumes; a clean pour is not taken for a spill. Real MuJoCo: the simulated liquid's drops land on the
table and stay there as puddles (drivers/sim/liquid.py)."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from bt_runtime.tree.treefile import read_tree
from drivers.evaluation.trials import run_trial
from drivers.sim.liquid import ML_PER_DROP

TREES = Path(__file__).resolve().parents[2] / "trees"


def _aim_pours_off(monkeypatch, shift):
    """Every pour ends `shift` (x, y, z; m, base frame) from where its tree aims it."""
    import skills.nodes

    request = skills.nodes.Skill._request

    def aimed(self):
        r = request(self)
        return dataclasses.replace(r, goal=(r.goal[0] + np.asarray(shift), r.goal[1])) if r.skill == "pour" else r
    monkeypatch.setattr(skills.nodes.Skill, "_request", aimed)


def _run(seed: int):
    """pour_drink on the cell of `seed`: (its failure, or "", the simulated cell)."""
    from bt_runtime.core.backend import arrange_cell, make_backend
    from bt_runtime.core.context import Context
    from bt_runtime.run.runner import Runner, tree_failure
    from bt_runtime.tree.loader import build_tree

    backend = make_backend("sim", {"seed": seed, "headless": True})
    try:
        doc = read_tree(TREES / "pour_drink.yaml")
        arrange_cell(backend, doc.setup, "pour_drink.yaml")
        tree = build_tree(doc, {}, Context(clock=backend.clock, services=backend.services, seed=seed))
        result = Runner(tree, rate=50, time_limit=300).run()
        cell = backend.services["sim"]
        return ("" if result.status.name == "SUCCESS" else tree_failure(tree.root)), cell.in_glass, cell.liquid.on_table
    finally:
        backend.close()


@pytest.mark.slow
@pytest.mark.parametrize("shift, spilt, poured", [((0.06, 0.0, 0.0), 20, 0), ((0.03, 0.0, 0.0), 1, 19)],
                         ids=["all of it", "one drop"])
def test_a_pour_aimed_off_the_glass_fails_naming_the_spilt_and_poured_volumes(monkeypatch, shift, spilt, poured):
    """Aimed 6 cm past the glass the whole pour lands on the table; 3 cm past, one drop of 20 hits the rim and
    falls outside. The tree fails at the first look after the pour, and pours no more."""
    _aim_pours_off(monkeypatch, shift)
    failure, in_glass, on_table = _run(1)
    assert (on_table, in_glass) == (spilt, poured)   # the ground truth: the drops on the table, in the glass
    found = re.search(r"nothing spilt: spilt: ([\d.]+) mL seen on the table round the glass .*; ([\d.]+) mL poured into it",
                      failure)
    assert found, failure
    assert float(found.group(1)) == pytest.approx(spilt * ML_PER_DROP, rel=0.1)
    assert float(found.group(2)) == pytest.approx(poured * ML_PER_DROP, abs=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("seed, level", [(3000, 1), (3001, 1), (4000, 2), (4001, 2)])
def test_a_clean_pour_is_not_taken_for_a_spill(seed, level):
    """Nothing spilt (the judge's not_spilled holds), and the tree, which looked for a spill after the pour,
    succeeds; at level 2 with the camera's hand-eye and intrinsics errors."""
    trial = run_trial(read_tree(TREES / "pour_drink.yaml"), seed, {}, options={"randomize": level})
    assert trial.success, trial.causes
