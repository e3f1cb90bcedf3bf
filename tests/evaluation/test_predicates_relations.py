"""`on_top_of` and `inside` on a real simulated cell: objects dropped where a test wants them and left to
settle under MuJoCo's physics, judged from its contacts and geometry."""

import textwrap

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import UserError
from drivers.evaluation.expectations import check
from drivers.evaluation.judges import Judge
from drivers.sim import scene


def drop(cell, name, xyz, settle=0.5):
    """Put `name` at `xyz` (upright) and let the physics run `settle` s."""
    scene.set_pose(cell.model, cell.data, name, np.asarray(xyz, float), Rotation.identity())
    mujoco.mj_forward(cell.model, cell.data)
    cell.step(settle)


def verdict(cell, tmp_path, expect: str):
    path = tmp_path / "t.yaml"
    path.write_text("version: 1\nexpect:\n  done:\n" + textwrap.indent(expect, "    ") + "root: Success\n")
    doc = read_tree(path)
    judge = Judge(cell, doc.expect, doc.blackboard)
    judge.tick(0.0)
    return judge.verdict(True)


def test_a_cube_dropped_on_another_is_on_top_of_it_and_not_of_the_table_cube_beside(cell, tmp_path):
    base, _ = cell.object_pose("green_cube")
    drop(cell, "red_cube", base + [0.0, 0.0, 0.045])
    assert cell.object_pose("red_cube")[0][2] > base[2] + 0.03   # it stays stacked
    v = verdict(cell, tmp_path, "- on_top_of: {object: red_cube, support: green_cube}\n"
                                "- on_top_of: {object: green_cube, support: red_cube}\n"
                                "- on_top_of: {object: red_cube, support: blue_cube}\n")
    assert v.subtasks == {"done": [True, False, False]}
    assert "green_cube not on the red_cube: touches it only from the side or below" in v.causes[0]
    assert "red_cube not on the blue_cube: does not touch it" in v.causes[1]


def test_on_top_of_the_tray_and_inside_the_basket(cell, tmp_path):
    tray, _ = cell.object_pose("tray")
    basket, _ = cell.object_pose("basket")
    drop(cell, "red_cube", tray + [0.02, 0.0, 0.035])
    drop(cell, "blue_cube", basket + [0.0, 0.02, 0.03])
    v = verdict(cell, tmp_path, "- on_top_of: {object: red_cube, support: tray}\n"
                                "- inside: {object: blue_cube, container: basket}\n"
                                "- inside: {object: red_cube, container: basket}\n"
                                "- on_top_of: {object: blue_cube, support: basket}\n")
    assert v.subtasks == {"done": [True, True, False, True]}
    assert "red_cube not inside the basket" in v.causes[0]


def test_a_cube_on_the_table_beside_the_basket_is_not_inside_it(cell, tmp_path):
    basket, _ = cell.object_pose("basket")
    drop(cell, "red_cube", basket + [0.0, 0.13, 0.025])
    v = verdict(cell, tmp_path, "- inside: {object: red_cube, container: basket}\n")
    assert v.subtasks == {"done": [False]}


@pytest.mark.parametrize("expect, message", [
    ("- on_top_of: {object: red_cube, support: tabel}\n", "'support' must be one of"),
    ("- inside: {object: red_cube, in: basket}\n", "unknown argument 'in'"),
])
def test_a_bad_relation_is_refused_before_any_trial(tmp_path, expect, message):
    path = tmp_path / "t.yaml"
    path.write_text("version: 1\nexpect:\n  done:\n" + textwrap.indent(expect, "    ") + "root: Success\n")
    doc = read_tree(path)
    with pytest.raises(UserError, match=message):
        check(doc.expect, doc.blackboard)
