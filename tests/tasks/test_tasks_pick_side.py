"""The drinks taken with the learned side pick (TAKE_SIDE's dmp) instead of straight moves, in MuJoCo."""

from pathlib import Path

import pytest

from bt_runtime.treefile import read_tree
from drivers.evaluation.trials import run_trial

TREES = Path(__file__).resolve().parents[2] / "trees"
LEARNED = {"bottle_pick_method": "dmp", "glass_pick_method": "dmp"}


@pytest.mark.slow
@pytest.mark.parametrize("name,overrides", [("pour_drink.yaml", {"bottle_pick_method": "dmp"}),
                                            ("prepare_mixture.yaml", LEARNED)], ids=["bottle", "bottles and glass"])
def test_the_drinks_are_taken_with_the_learned_side_pick(name, overrides):
    trial = run_trial(read_tree(TREES / name), 3000, overrides)
    assert trial.success, trial.causes
    assert all(all(v) for v in trial.subtasks.values())
