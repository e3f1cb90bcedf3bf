"""The simulated teacher demonstrates from the trees' own poses.

The teacher (drivers/sim/teacher.py) cannot read the tree files at import (the drivers do not load trees),
so it repeats two poses as literals: where a demonstrated pick or place starts (`high`) and where the
recipe puts a used bottle (`aside`). Demonstrations from elsewhere re-target worse from where the trees
start the skills; these tests keep the literals in step with trees/common.yaml.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from bt_runtime.treefile import read_tree
from drivers.sim import teacher

POSES = read_tree(Path(__file__).resolve().parents[2] / "trees" / "common.yaml").poses


def test_the_teachers_high_is_the_trees_high_tool_down():
    high = POSES["high"].value
    assert np.allclose(teacher.HIGH, high["position"])
    down = teacher.DOWN.inv() * Rotation.from_quat(high["orientation"])
    assert np.degrees(down.magnitude()) < 1e-6


def test_the_teachers_aside_spot_is_where_the_trees_put_a_bottle_aside():
    assert np.allclose(teacher.ASIDE, POSES["aside"].value["position"][:2])


def test_the_cube_trees_start_the_place_where_the_teacher_demonstrated_it():
    # PICK_PLACE_CHECKED carries the cube to `approach` from the spot: PLACE_FROM from where the gripper
    # opens, which is `offset` above the spot; written out as a literal in the trees, it must follow both
    trees = Path(__file__).resolve().parents[2] / "trees"
    ports = yaml.safe_load((trees / "checks.yaml").read_text())["subtrees"]["PICK_PLACE_CHECKED"]["ports"]
    assert np.allclose(ports["approach"]["default"], teacher.PLACE_FROM + ports["offset"]["default"])
    root = yaml.safe_load((trees / "pick_and_place.yaml").read_text())["root"]
    call = next(c["SubTree"] for c in root["Sequence"]["children"]
                if "SubTree" in c and c["SubTree"]["ref"] == "PICK_PLACE_CHECKED")
    assert np.allclose(call["approach"], teacher.PLACE_FROM + call["offset"])
