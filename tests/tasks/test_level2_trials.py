"""Level-2 trials that failed for a reason found in the simulation, run again (simulated, slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bt_runtime.tree.treefile import read_tree
from drivers.evaluation.trials import run_trial

TREES = Path(__file__).resolve().parents[2] / "trees"
SHAKE_ONLY = """\
version: 2
name: shake_only
include: ["{common}"]
expect:
  shake:
    - shaken: {{object: glass, capped: true, like: shake}}
root:
  Sequence:
    children:
      - SubTree: {{ref: HOME}}
      - SubTree: {{ref: SHAKE}}
      - SubTree: {{ref: HOME}}
"""


@pytest.mark.slow
def test_bottle_a_put_back_at_its_place_still_stands_when_the_arm_looks_at_it():
    """Seed 4005: bottle_a stands in the corner of its level-2 box that the arm at the drinks' view reaches
    into; after the pour the look from there knocked the bottle over (tilted 61 deg, 32 mL spilt)."""
    trial = run_trial(read_tree(TREES / "pour_drink_hrc.yaml"), 4005, {}, options={"randomize": 2})
    assert trial.success, trial.causes


@pytest.mark.slow
def test_a_glass_standing_far_from_the_shake_demos_is_shaken_like_them(tmp_path):
    """Seed 4000: the glass stands 7 cm from where the shake demonstrations start; the skill's own move
    there was measured as part of the shake (1.92 Hz for the demos' 2.30). SHAKE moves there first."""
    path = tmp_path / "shake_only.yaml"
    path.write_text(SHAKE_ONLY.format(common=TREES / "common.yaml"))
    trial = run_trial(read_tree(path, include_dirs=[TREES]), 4000, {}, options={"randomize": 2})
    assert trial.success, trial.causes


@pytest.mark.slow
@pytest.mark.parametrize("seed, why", [
    (4005, "bottle_a stands under HOME, its cap 2.2 mm from the open fingers; then the first two cubes, a "
           "centimetre or two off their spots, left the third no spot with its fingers' reach clear"),
    (4013, "bottle_b's cap over a corner of the basket's tag from the table view: the basket seen tilted 12 deg"),
    (4016, "the green cube's grasp opened the fingers along the line to the blue cube, 2.9 mm from its corner"),
    (4019, "the learned place's way over the basket's far corner is out of the arm's reach"),
])
def test_collect_objects_at_level_2(seed, why):
    trial = run_trial(read_tree(TREES / "collect_objects.yaml"), seed, {}, options={"randomize": 2})
    assert trial.success, (why, trial.causes)
