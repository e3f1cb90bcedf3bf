"""`inserted` on the insertion cell (scene_insert.xml), the peg put where a test wants it and left to the
physics: in the hole it rests, square to it and within a millimetre of its axis; let go over the hole
turned, or off its axis, it stays out (what makes a plain PLACE fail there); and `validate` refuses an
`inserted` of objects that are no peg or no hole."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import UserError
from drivers.evaluation.expectations import check, problems
from drivers.evaluation.judges import Judge
from drivers.sim import SimCell, scene

INSERTED = "expect:\n  insert:\n    - inserted: {object: peg, into: hole_block}\n"


@pytest.fixture(scope="module")
def sim():
    return SimCell("scene_insert", seed=3)


@pytest.fixture
def cell(sim):
    sim.reset(3)
    return sim


def tree(tmp_path, expect: str = INSERTED):
    path = tmp_path / "insert.yaml"
    path.write_text("version: 2\nname: insert\n" + expect + "root: {Wait: {seconds: 0.2}}\n")
    return read_tree(path)


def drop(cell, offset=(0.0, 0.0), height=0.01, yaw_deg=0.0, seconds=2.0) -> np.ndarray:
    """Let the peg go `height` over the hole's mouth (its bottom), `offset` (m, the block's frame) off its
    axis, turned `yaw_deg` from square; step `seconds`; the peg's height over the last half second."""
    mouth = cell.data.site("hole").xpos.copy()
    block = Rotation.from_matrix(cell.data.site("hole").xmat.reshape(3, 3))
    scene.set_pose(cell.model, cell.data, "peg", mouth + block.apply([*offset, height]),
                   block * Rotation.from_euler("z", yaw_deg, degrees=True))
    mujoco.mj_forward(cell.model, cell.data)
    heights = []
    for _ in range(int(round(seconds / 0.01))):
        cell.step(0.01)
        heights.append(cell.object_pose("peg")[0][2])
    return np.array(heights[-50:])


def verdict(cell, doc):
    judge = Judge(cell, doc.expect, dict(doc.blackboard))
    judge.tick(0.0)
    return judge.verdict(True)


# the default cell's layout of seed 3 as drivers/sim/scene.py drew it before the insertion cell existed
# (main at 21b6a0a): x, y of each object, m
BEFORE = {"basket": (0.445139, 0.289472), "tray": (0.538076, -0.09507), "red_cube": (0.309413, -0.176687),
          "green_cube": (0.385974, -0.226542), "blue_cube": (0.291298, -0.298661), "bottle_a": (0.305208, 0.089514),
          "bottle_b": (0.287052, 0.205942), "glass": (0.483418, 0.070089)}


def test_the_default_cell_is_laid_out_as_before_the_variant():
    # the variant's objects come last in the placement, and a cell places only the objects it has
    default, variant = SimCell(seed=3), SimCell("scene_insert", seed=3)
    assert scene.present(default.model) == tuple(BEFORE)
    assert scene.present(variant.model) == (*BEFORE, "hole_block", "peg")
    for name, xy in BEFORE.items():
        assert np.allclose(default.object_pose(name)[0][:2], xy, atol=1e-6), name


def test_a_peg_put_square_into_the_hole_rests_there_and_is_inserted(cell, tmp_path):
    heights = drop(cell)
    depth, off, tilt = cell.insertion("peg", "hole_block")
    assert depth > 0.029 and off < 0.001 and tilt < 0.5          # down to the table (the hole is 30 mm deep)
    assert np.ptp(heights) < 5e-5 and heights.min() > -5e-4        # at rest, not sinking through the table
    assert verdict(cell, tree(tmp_path)).subtasks == {"insert": [True]}


@pytest.mark.parametrize("offset, yaw", [((0.0, 0.0), 20.0), ((0.003, 0.0), 0.0)])
def test_a_peg_let_go_over_the_hole_turned_or_off_its_axis_stays_out(cell, tmp_path, offset, yaw):
    drop(cell, offset, yaw_deg=yaw)
    v = verdict(cell, tree(tmp_path))
    assert v.subtasks == {"insert": [False]}
    assert v.causes[0].startswith("insert: peg not in the hole of hole_block: ")


def test_a_peg_standing_on_the_table_is_not_inserted(cell, tmp_path):
    v = verdict(cell, tree(tmp_path))
    assert v.subtasks == {"insert": [False]} and "mm off its axis" in v.causes[0]


def test_validate_refuses_an_inserted_of_other_objects(tmp_path):
    bad = tree(tmp_path, "expect:\n  insert:\n    - inserted: {object: red_cube, into: hole_block}\n")
    assert "'object' must be one of peg, got 'red_cube'" in problems(bad)[0]
    with pytest.raises(UserError, match="'into' must be one of hole_block, got 'tray'"):
        check(tree(tmp_path, "expect:\n  insert:\n    - inserted: {object: peg, into: tray}\n").expect, {})
    assert problems(tree(tmp_path)) == []


def test_the_default_cell_has_no_hole():
    with pytest.raises(KeyError, match="no hole"):
        SimCell(seed=3).insertion("peg", "hole_block")
