"""The HRC trees at randomisation level 2 with a person who does not do what the tree expects: late (every
answer after the ask's timeout), refusing, or doing what was asked to a held object but standing it on the
table instead of leaving it in the gripper (`--human misplace`). Each run ends in a failure that names what
was missing, with the cell safe: nothing spilt or knocked over, the gripper empty and the arm home."""

from pathlib import Path

import numpy as np
import pytest
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime import Context, Runner
from bt_runtime.core.backend import arrange_cell, make_backend
from bt_runtime.run.runner import tree_failure
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree

TREES = Path(__file__).parents[2] / "trees"
HOME = [0.369, 0.0, 0.197]
ASK_S = 5   # the trees' ask timeout, lowered so that a late person costs 3 asks of 5 s

PEOPLE = {   # backend options, what the failure names
    "late": ({"human_delay": ASK_S + 1, "human_jitter": 0}, "no answer within 5 s"),
    "refusing": ({"human": "refuse"}, "refused"),
    "misplacing": ({"human": "misplace"}, "not given back"),
}


@pytest.mark.slow
@pytest.mark.parametrize("person", PEOPLE)
@pytest.mark.parametrize("tree", ["pour_drink_hrc", "prepare_mixture_hrc"])
def test_a_person_the_tree_did_not_expect_ends_it_safely_saying_what_was_missing(tree, person, caplog):
    options, named = PEOPLE[person]
    backend = make_backend("sim", {"seed": 4000, "randomize": 2, **options})
    try:
        doc = read_tree(TREES / f"{tree}.yaml")
        arrange_cell(backend, doc.setup, str(doc.path))
        built = build_tree(doc, {"timeout": ASK_S}, Context(clock=backend.clock, services=backend.services, seed=4000))
        result = Runner(built, rate=50, time_limit=600).run()
        cell = backend.services["sim"]
        said = tree_failure(built.root) + " " + caplog.text
        assert result.status == Status.FAILURE and result.reason == "finished"
        assert named in said, said
        assert cell.spilled == 0
        for name in ("bottle_a", "bottle_b", "glass"):
            up = Rotation.from_quat(cell.object_pose(name)[1]).apply([0.0, 0.0, 1.0])[2]
            assert np.degrees(np.arccos(min(1.0, up))) < 10, f"{name} knocked over"
        assert cell.held() is None
        assert np.allclose(backend.services["robot"].state().position, HOME, atol=0.01)
    finally:
        backend.close()
