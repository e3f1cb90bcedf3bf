"""The views a bottle is looked at from keep the arm clear of where that bottle can stand at level 2.

At randomisation level 2 the objects' placement boxes are twice as large (drivers/sim/randomize.py); at
the drinks' view the arm reached up to 12 mm into the corner of bottle_a's box nearest the glass, and
the move there knocked over bottle_a put back at its place (pour_drink_hrc, level 2, seed 4005). The
trees look at bottle_a from the cubes' side instead (`drinks_side`); this checks every bottle's view
against its box with MuJoCo's geom distances, the arm posed at the view by inverse kinematics.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree
from drivers import kinematics
from drivers.sim import randomize, scene
from drivers.sim.cell import SimCell

TREES = Path(__file__).resolve().parents[2] / "trees"
CLEARANCE = 0.02   # m: the arm at a view at least this far from the bottle wherever it stands
BOTTLE_PARTS = ("{b}", "{b}_neck", "{b}_cap")
FREE = set(scene.PLACEMENT) | {"bottle_a_cap", "bottle_b_cap", "glass_lid"}


def views_of_bottles() -> list[tuple[str, str, str]]:
    """(tree, bottle, view) for the bottles the shipped pouring trees take and put back."""
    out = []
    for name in ("pour_drink", "pour_drink_hrc"):
        board = read_tree(TREES / f"{name}.yaml").blackboard
        out.append((name, board["bottle"], board["bottle_view"]))
    for drink in read_tree(TREES / "mixture.yaml").blackboard["recipe"]:
        out.append(("mixture", drink["bottle"], drink["view"]))
    return out


def clearance(cell: SimCell, view: str, bottle: str, spread: float) -> float:
    """The least distance (m) between the arm posed at `view` and `bottle` over a grid of its placement box."""
    model, data = cell.model, cell.data
    pose = read_tree(TREES / "common.yaml").poses[f"look_{view}"].value
    data.qpos[:6] = kinematics.ik(np.asarray(pose["position"]), np.asarray(pose["orientation"]), kinematics.HOME)
    arm = [g for g in range(model.ngeom) if model.geom_bodyid[g] > 0
           and model.body(model.body_rootid[model.geom_bodyid[g]]).name not in FREE
           and not model.body(model.body_rootid[model.geom_bodyid[g]]).name.startswith("drop")
           and (model.geom_contype[g] or model.geom_conaffinity[g])]
    parts = [model.geom(p.format(b=bottle)).id for p in BOTTLE_PARTS]
    (x, y), jitter = scene.PLACEMENT[bottle][0], np.asarray(scene.PLACEMENT[bottle][1]) * spread
    least = np.inf
    for dx in np.linspace(-jitter[0], jitter[0], 9):
        for dy in np.linspace(-jitter[1], jitter[1], 9):
            scene.set_pose(model, data, bottle, np.array([x + dx, y + dy, 0.0]), Rotation.identity())
            scene.set_pose(model, data, f"{bottle}_cap", np.array([x + dx, y + dy, 0.205]), Rotation.identity())
            mujoco.mj_forward(model, data)
            least = min(least, *(mujoco.mj_geomDistance(model, data, a, b, 0.2, None) for a in arm for b in parts))
    return least


@pytest.fixture(scope="module")
def cell():
    cell = SimCell()
    yield cell
    cell.close()


SPREAD = 1 + randomize.LEVELS[2].spread_pct / 100


@pytest.mark.parametrize("tree,bottle,view", views_of_bottles(), ids=lambda v: str(v))
def test_a_bottles_view_keeps_the_arm_clear_of_its_level2_box(cell, tree, bottle, view):
    assert clearance(cell, view, bottle, SPREAD) >= CLEARANCE, \
        f"{tree}: the arm at view {view} comes within {CLEARANCE * 1000:.0f} mm of {bottle} in its level-2 box"


def test_the_check_finds_the_drinks_view_in_bottle_a_s_box(cell):
    assert clearance(cell, "drinks", "bottle_a", SPREAD) < 0
