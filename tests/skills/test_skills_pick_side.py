"""The learned side pick (skill pick_side, TAKE_SIDE in trees/common.yaml): it re-targets to a bottle where
none was demonstrated, coming down onto it from above; the glass's (skill pick_side_glass) comes down with
the fingers astride its lid by every method; and the tree's choice of method is checked."""

import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime import load_tree
from bt_runtime.cli.main import main
from bt_runtime.core.poses import side_grasp
from bt_runtime.util.errors import TreeError
from drivers.robot import Limits
from skills.library import SkillLibrary
from skills.nodes import Request, event_to_end, generate, gripper_event

ROOT = Path(__file__).resolve().parents[2]
HIGH = (np.array([0.40, 0.0, 0.32]), np.array([1.0, 0.0, 0.0, 0.0]))   # trees/common.yaml's `high`, where it starts
APPROACH = np.radians(105)                                           # PICK_SIDE's default approach
TANGENT = np.array([np.cos(APPROACH), np.sin(APPROACH), 0.0])
GRASP_R = side_grasp(TANGENT)
BOTTLE_TOP = 0.11   # m above its grasp height (0.09 of 0.20)
LID_TOP = 0.048     # the glass's lid top (0.108 m) above its grasp height (0.06 m)
LID_GAP = 0.0045    # m a side between the open fingers (85 mm) and the lid (76 mm)


class _Arm:
    limits = Limits()


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """Models trained once for the module from the demonstrations in data/demos."""
    return SkillLibrary(tmp_path_factory.mktemp("models"), ROOT / "data" / "demos")


@pytest.fixture(scope="module")
def model(library):
    return library.model("pick_side", "dmp")


def test_the_side_pick_re_targets_to_a_bottle_where_none_was_demonstrated(model):
    grasp = np.array([0.30, 0.12, 0.09])
    displacement = event_to_end(model)
    end = (grasp + displacement[0], (GRASP_R * displacement[1]).as_quat())
    raw = model.generate(start=HIGH, goal=end, dt=0.01)
    k, closes = gripper_event(raw.gripper)
    assert closes
    # the learned motion itself generalises to within a couple of cm (the Skill node bends in the rest)
    assert np.linalg.norm(raw.position[k] - grasp) < 0.02
    assert np.degrees((Rotation.from_quat(raw.orientation[k]) * GRASP_R.inv()).magnitude()) < 2.0

    (to_grasp, lift), closes = generate(Request(_Arm(), model, HIGH, (grasp, GRASP_R.as_quat()),
                                                model.mean_duration, "event", None, 0.0, "bottle_a", "pick_side"))
    assert closes
    assert np.linalg.norm(to_grasp.position[-1] - grasp) < 0.001
    assert np.degrees((Rotation.from_quat(to_grasp.orientation[-1]) * GRASP_R.inv()).magnitude()) < 0.5
    # down onto it: beside the bottle (from its top to the grasp) the open fingers (85 mm apart) stay
    # astride it (60 mm), drifting across their axis (tool y) at most 10 mm at its top (measured 6.6 mm:
    # a DMP re-targeted to a new goal comes down slightly aslant) and 5 mm near the grasp (3.3 mm)
    p = to_grasp.position
    across = np.abs((p - grasp) @ GRASP_R.apply([0, 1.0, 0]))
    beside = (p[:, 2] > grasp[2] + 0.005) & (p[:, 2] < grasp[2] + BOTTLE_TOP)
    near = (p[:, 2] > grasp[2] + 0.005) & (p[:, 2] < grasp[2] + 0.02)
    assert beside.sum() > 20 and near.sum() > 5
    assert np.max(across[beside]) < 0.010 and np.max(across[near]) < 0.005
    assert p[:, 2].min() > grasp[2] - 0.003
    assert lift.position[-1][2] - grasp[2] > 0.08     # and lifts it clear of the table


@pytest.mark.parametrize("method", ["bc", "dmp", "gmm"])
@pytest.mark.parametrize("glass", [(0.50, 0.10), (0.515, 0.07)], ids=["nominal", "evaluation seeds"])
def test_the_glass_side_pick_comes_down_with_the_fingers_astride_the_lid(library, method, glass):
    # measured beside the lid, across the fingers' axis: BC 0.5 and 0.6 mm, the DMP 0.6 and 0.7, GMM-GMR
    # 0.4 and 0.3; on the bottles' and the glass's demos together (skill pick_side) BC in the world frame
    # came down 34 and 35 mm off (the fingers closed beside the glass in every prepare_mixture trial), in
    # the heading frame 3.8 and 5.2, the DMP 7.4 and 7.8, GMM-GMR 5.3 and 5.6
    model = library.model("pick_side_glass", method)
    grasp = np.array([*glass, 0.06])
    (to_grasp, _), closes = generate(Request(_Arm(), model, HIGH, (grasp, GRASP_R.as_quat()),
                                             model.mean_duration, "event", None, 0.0, "glass", "pick_side_glass"))
    assert closes
    p = to_grasp.position
    across = np.abs((p - grasp) @ GRASP_R.apply([0, 1.0, 0]))
    beside = (p[:, 2] > grasp[2] + 0.005) & (p[:, 2] < grasp[2] + LID_TOP)
    assert beside.sum() > 20
    assert np.max(across[beside]) < LID_GAP


BOTTLE_GAP = 0.0125  # m a side between the open fingers (85 mm) and a bottle (60 mm)


@pytest.mark.slow
def test_bc_comes_down_astride_every_bottle_from_the_mixed_side_pick_demos(library):
    # the bottles stand behind the carry pose, the glass before it, and BC's state (the deviation from the
    # start-to-goal line) does not say which way the goal lies: taken in the world frame it learned a
    # blend and came down 19.1 mm off at bottle_b's place (0.33, 0.20), past the 12.5 mm clearance (it
    # knocked bottle_b over in the thesis preset's mixtures); in the heading frame 0.3 mm, at most
    # 10.9 mm over the bottles' spread
    model = library.model("pick_side", "bc")
    worst = {}
    for x in (0.27, 0.30, 0.33):
        for y in (0.06, 0.12, 0.17, 0.20, 0.23):
            grasp = np.array([x, y, 0.09])
            (to_grasp, _), closes = generate(Request(_Arm(), model, HIGH, (grasp, GRASP_R.as_quat()),
                                                     model.mean_duration, "event", None, 0.0, "bottle_b",
                                                     "pick_side"))
            assert closes
            p = to_grasp.position
            beside = (p[:, 2] > grasp[2] + 0.005) & (p[:, 2] < grasp[2] + BOTTLE_TOP)
            assert beside.sum() > 20
            worst[(x, y)] = np.max(np.abs((p[beside] - grasp) @ GRASP_R.apply([0, 1.0, 0])))
    assert worst[(0.33, 0.20)] < 0.003
    assert max(worst.values()) < BOTTLE_GAP


def _take_side_tree(tmp_path, method: str) -> Path:
    shutil.copy(ROOT / "trees" / "common.yaml", tmp_path / "common.yaml")
    path = tmp_path / "take.yaml"
    path.write_text("version: 1\nname: take\ninclude: [common.yaml]\nblackboard: {how: dpm}\nroot:\n"
                    f"  SubTree: {{ref: TAKE_SIDE, object: bottle_a, method: {method}, out: \"{{at}}\"}}\n")
    return path


def test_a_misspelt_pick_method_in_a_tree_file_is_invalid(tmp_path, capsys):
    assert main(["validate", str(_take_side_tree(tmp_path, "dpm"))]) == 2
    assert ("port 'method' must be one of 'straight', 'dmp', 'gmm', 'bc', got 'dpm' (did you mean 'dmp'?)"
            in capsys.readouterr().err)


def test_a_misspelt_pick_method_on_the_blackboard_fails_before_anything_moves(tmp_path):
    with pytest.raises(TreeError) as refused:  # a default, known before the run: refused when the file is read
        load_tree(_take_side_tree(tmp_path, '"{how}"'))
    assert [p.split(": ", 1)[1] for p in refused.value.problems] == [
        "SubTree 'TAKE_SIDE': port 'method' must be one of 'straight', 'dmp', 'gmm', 'bc', got 'dpm' (did you mean "
        f"'dmp'?), read from {{method}} = /how (the tree's blackboard default at {tmp_path / 'take.yaml'}:4:14)"]
