"""INSERT in MuJoCo: trees/insert_peg.yaml run once on the insertion cell (scene_insert.xml), the learned
pick and insert trained from the demos in data/demos, judged by its expect: (held, inserted); and the
same tree with the learned PLACE letting the peg go over the hole, as PLACE puts things on a target:
the peg does not go in, and the tree's own look (ObjectAt) sees it."""

from pathlib import Path

import pytest

from bt_runtime.tree.treefile import read_tree
from drivers.evaluation.trials import run_trial

TREE = Path(__file__).resolve().parents[2] / "trees" / "insert_peg.yaml"
SCENE = {"scene": "scene_insert"}


@pytest.mark.slow
def test_the_learned_insert_puts_the_peg_in_the_hole():
    trial = run_trial(read_tree(TREE), 3000, {}, options=SCENE)
    assert trial.success, trial.causes
    assert trial.subtasks == {"pick": [True], "insert": [True]}
    assert trial.methods == {"pick": ["dmp"], "insert": ["dmp"]}


@pytest.mark.slow
def test_the_learned_place_over_the_hole_does_not_put_it_in():
    plain_place = {"insert_skill": "place", "insert_depth": 0.08, "insert_to": "position"}
    trial = run_trial(read_tree(TREE), 3000, plain_place, options=SCENE)
    assert trial.subtasks == {"pick": [True], "insert": [False]}
    assert trial.tree_status == "FAILURE" and trial.causes[0].startswith("tree finished: ObjectAt: peg not where it was put")
    assert any("peg not in the hole of hole_block" in cause for cause in trial.causes)


@pytest.mark.slow
def test_the_scripted_teacher_records_an_insert_that_ends_in_the_hole(tmp_path):
    from drivers.recorder import record_sim
    from skills.demos import load_demos

    written = record_sim("insert", tmp_path, count=1, seed=0, log=lambda _: None)
    assert [p.name for p in written] == ["insert_000.csv"]   # kept: the peg went 25 mm or more into the hole
    demo = load_demos(tmp_path)[0]
    assert demo.y[0, 7] < 500 and demo.y[-1, 7] > 800          # held from the start, let go by the end
