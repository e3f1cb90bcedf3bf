"""The named poses of the shipped trees keep clear of a half turn from one another.

A move between two orientations a half turn apart has no shortest way round: the direction a straight
move turns then hangs on the last decimals of where it starts, which differ between the simulated arm
(its own forward kinematics) and the xArm (the pose the controller reports, rounded). The two then wind
the wrist opposite ways; on the emulated xArm, pick_and_place's look at the cubes after the one at the
table (exactly 180 degrees apart) wound joint 6 to its -360 degree limit, and the driver refused the
learned place that followed.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree

TREES = Path(__file__).resolve().parents[2] / "trees"
MAX_TURN_DEG = 160.0   # a margin far above any rounding, and a direction that is plainly shortest


def _orientations(path: Path) -> dict[str, np.ndarray]:
    poses = read_tree(path).poses
    return {name: np.asarray(p.value["orientation"]) for name, p in poses.items() if "orientation" in p.value}


@pytest.mark.parametrize("path", sorted(TREES.glob("*.yaml")), ids=lambda p: p.name)
def test_no_two_named_poses_are_near_a_half_turn_apart(path):
    orientations = _orientations(path)
    for (a, qa), (b, qb) in itertools.combinations(orientations.items(), 2):
        turn = np.degrees((Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude())
        assert turn < MAX_TURN_DEG, f"{path.name}: poses {a} and {b} are {turn:.1f} deg apart"


def test_the_check_finds_the_half_turn_it_is_for():
    table = Rotation.from_euler("xyz", [150, 0, 90], degrees=True)
    cubes_before = Rotation.from_euler("xyz", [180, 0, -90], degrees=True)
    assert np.degrees((table.inv() * cubes_before).magnitude()) > MAX_TURN_DEG
