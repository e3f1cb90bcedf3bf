"""The learned place (skill place, trees/common.yaml's PLACE) from where the cube trees start it
(trees/checks.yaml's PICK_PLACE_CHECKED runs it with `relative_start` from `high`): every
method stays inside the workspace box and the limits, lets go at the spot, comes down onto it from above
and goes back up from it, on the tray (pick_and_place) and in the basket (collect_objects)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from drivers.execution import check_trajectory, time_path
from drivers.robot import Limits
from drivers.sim.teacher import PLACE_FROM
from skills.library import SkillLibrary
from skills.nodes import Request, generate

ROOT = Path(__file__).resolve().parents[2]
DOWN = np.array([1.0, 0.0, 0.0, 0.0])   # the tool as `high` leaves it
# FreeSpot's spots (the cube's centre on the target): the default cell's middle, the corners it packs
# from (seed 3000's), and the farthest a level-1 layout reaches (the tray's far corner)
SPOTS = {"tray": [[0.52, -0.10, 0.0106], [0.4916, -0.1612, 0.0106], [0.645, -0.175, 0.0106], [0.42, 0.0, 0.0106]],
         "basket": [[0.47, 0.30, 0.0402], [0.403, 0.2557, 0.0402], [0.439, 0.3297, 0.0402], [0.57, 0.38, 0.0402]]}


def _tree_offsets() -> dict[str, np.ndarray]:
    """Target -> the offset (where the gripper opens above the spot) the cube trees give PICK_PLACE_CHECKED."""
    ports = yaml.safe_load((ROOT / "trees" / "checks.yaml").read_text())["subtrees"]["PICK_PLACE_CHECKED"]["ports"]
    tray_call = yaml.safe_load((ROOT / "trees" / "pick_and_place.yaml").read_text())["root"]["Sequence"]["children"][0]
    return {"tray": np.array(tray_call["SubTree"]["offset"]), "basket": np.array(ports["offset"]["default"])}


def _place_call() -> dict:
    """The place Skill of PICK_PLACE_CHECKED, as the tree file writes it (wherever in the subtree it is)."""
    def skills(node):
        if isinstance(node, dict):
            if isinstance(node.get("Skill"), dict):
                yield node["Skill"]
            for value in node.values():
                yield from skills(value)
        elif isinstance(node, list):
            for item in node:
                yield from skills(item)
    subtree = yaml.safe_load((ROOT / "trees" / "checks.yaml").read_text())["subtrees"]["PICK_PLACE_CHECKED"]
    (place,) = [call for call in skills(subtree["root"]) if call.get("skill") == "place"]
    return place


class _Arm:
    limits = Limits()


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    return SkillLibrary(tmp_path_factory.mktemp("models"), ROOT / "data" / "demos")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["dmp", "gmm", "bc"])
def test_the_trees_start_the_place_where_it_was_demonstrated(library, method):
    """The trees derive where the place starts from the model (`relative_start`): where the demonstrations
    start relative to where their gripper opens, which is where the teacher taught them from."""
    assert _place_call()["relative_start"] is True
    release = np.array([0.5, -0.1, 0.04])
    (down, _), _ = generate(Request(_Arm(), library.model("place", method), (release, DOWN),
                                    (release, DOWN), 3.0, "event", None, 0.0, None, "place", relative_start=True))
    assert np.linalg.norm(down.position[0] - release - PLACE_FROM) < 0.01, down.position[0] - release


@pytest.mark.parametrize("method", ["dmp", "gmm", "bc"])
def test_the_place_from_the_trees_start_lets_go_at_the_spot_coming_down_from_above(library, method):
    model = library.model("place", method)
    for target, offset in _tree_offsets().items():
        for spot in np.array(SPOTS[target]):
            release = spot + offset
            here = (release + [0.0, 0.0, 0.2], DOWN)   # anywhere: the motion starts where its demos did
            (down, back), closes = generate(Request(_Arm(), model, here, (release, DOWN), model.mean_duration,
                                                    "event", None, 0.0, None, "place", relative_start=True))
            where = (method, target, list(spot))
            assert closes is False, where
            for part in (down, back):   # as the driver times and checks it: workspace box, limits, reach
                check_trajectory(time_path(part, Limits(), 0.01), Limits())
            assert np.linalg.norm(down.position[-1] - release) < 0.001, where
            # the held cube (40 mm) comes down onto the spot from above: below 5 cm over the release
            # within 1 cm of it (FreeSpot's spots lie 8 cm or more apart, the basket's walls stand 8 cm)
            low = down.position[:, 2] < release[2] + 0.05
            assert np.linalg.norm(down.position[low, :2] - release[:2], axis=1).max() < 0.01, where
            assert down.position[:, 2].min() > release[2] - 0.005, where
            # the open fingers go back up from it without pushing the cube or its neighbours
            low = back.position[:, 2] < release[2] + 0.05
            assert np.linalg.norm(back.position[low, :2] - release[:2], axis=1).max() < 0.01, where
            assert back.position[:, 2].min() > release[2] - 0.005, where
            assert back.position[-1][2] - release[2] > 0.08, where
