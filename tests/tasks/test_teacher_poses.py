"""The simulated teacher demonstrates from the trees' own poses.

The teacher (drivers/sim/teacher.py) cannot read the tree files at import (the drivers do not load trees),
so it repeats two poses as literals: where a demonstrated pick or place starts (`high`) and where the
recipe puts a used bottle (`aside`). Demonstrations from elsewhere re-target worse from where the trees
start the skills; these tests keep the literals in step with trees/common.yaml.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree
from drivers.sim import teacher

POSES = read_tree(Path(__file__).resolve().parents[2] / "trees" / "common.yaml").poses


def test_the_teachers_high_is_the_trees_high_tool_down():
    high = POSES["high"].value
    assert np.allclose(teacher.HIGH, high["position"])
    down = teacher.DOWN.inv() * Rotation.from_quat(high["orientation"])
    assert np.degrees(down.magnitude()) < 1e-6


def test_the_teachers_aside_spot_is_where_the_trees_put_a_bottle_aside():
    assert np.allclose(teacher.ASIDE, POSES["aside"].value["position"][:2])
