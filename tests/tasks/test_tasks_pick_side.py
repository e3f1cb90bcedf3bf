"""The drinks taken with the learned side pick (TAKE_SIDE's dmp, bc) instead of straight moves, in MuJoCo."""

import json
from pathlib import Path

import pytest

from bt_runtime.cli.main import main
from bt_runtime.tree.treefile import read_tree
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


@pytest.mark.slow
def test_the_handover_takes_the_bottle_with_the_learned_side_pick(tmp_path):
    log = tmp_path / "run.jsonl"
    assert main(["run", str(TREES / "pour_drink_hrc.yaml"), "--seed", "3000", "--set", "bottle_pick_method=bc",
                 "--log", str(log)]) == 0
    events = [json.loads(line) for line in log.read_text().splitlines()]
    nodes = {n["id"]: n for n in events[0]["nodes"]}
    ran = {nodes[e["node"]]["params"].get("skill") for e in events
           if e["ev"] == "status" and e["to"] == "SUCCESS" and nodes[e["node"]]["type"] == "Skill"}
    assert "pick_side" in ran
