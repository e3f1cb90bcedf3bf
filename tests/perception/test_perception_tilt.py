"""How far an object leans, from the pose of one of its tags: a bottle's side tag says upright or fallen
whichever way the bottle lies; a cube stands on any face; the simulated cell's tags follow the glossary."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers.sim.cell import SimCell
from perception import load_glossary
from perception.objects import observe

GLOSSARY = load_glossary()
ERROR = 0.1   # px RMS


def side_tag(normal_yaw_deg: float, lean: float = 0.0) -> np.ndarray:
    """T_base_tag of a tag on the side of an object standing upright (marker y up, z out along the yaw),
    the object then leaning `lean` degrees towards the tag's face."""
    yaw = np.radians(normal_yaw_deg)
    z = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    y = np.array([0.0, 0.0, 1.0])
    upright = Rotation.from_matrix(np.column_stack([np.cross(y, z), y, z]))
    T = np.eye(4)
    T[:3, :3] = (Rotation.from_rotvec(np.radians(lean) * np.cross(y, z)) * upright).as_matrix()
    T[:3, 3] = [0.3, 0.1, 0.1]
    return T


@pytest.mark.parametrize("yaw", [0, 90, 200])
def test_a_bottles_side_tag_shows_it_upright_or_fallen(yaw):
    bottle = GLOSSARY.get("bottle_a")
    assert observe(bottle, side_tag(yaw), ERROR, 0.0).tilt == pytest.approx(0, abs=1e-6)
    assert observe(bottle, side_tag(yaw, lean=10), ERROR, 0.0).tilt == pytest.approx(10, abs=1e-6)
    # fallen over, the tag facing up or sideways: 90 deg either way
    lying_up = side_tag(yaw, lean=90)
    lying_side = lying_up.copy()
    lying_side[:3, :3] = Rotation.from_rotvec(np.radians(90) * lying_up[:3, 1]).as_matrix() @ lying_up[:3, :3]
    for T in (lying_up, lying_side):
        assert observe(bottle, T, ERROR, 0.0).tilt == pytest.approx(90, abs=1e-6)


def test_a_cube_stands_on_any_face():
    cube = GLOSSARY.get("red_cube")
    assert cube.tag_up is None
    top = np.eye(4)
    for T in (top, side_tag(30), side_tag(30, lean=90)):
        assert observe(cube, T, ERROR, 0.0).tilt == pytest.approx(0, abs=1e-6)
    assert observe(cube, side_tag(30, lean=20), ERROR, 0.0).tilt == pytest.approx(20, abs=1e-6)


def test_the_cells_side_tags_have_the_markers_y_up_as_the_glossary_says():
    cell = SimCell(seed=3)
    try:
        ups = [(tag, T[:3, :3] @ np.asarray(GLOSSARY.by_id(tag).tag_up)) for tag, T in cell.tag_poses()
               if GLOSSARY.by_id(tag) is not None and GLOSSARY.by_id(tag).tag_up is not None]
        assert sorted(tag for tag, _ in ups) == [20] * 4 + [21] * 4 + [30] * 4   # four sides each
        assert all(up[2] > 0.999 for _, up in ups)
    finally:
        cell.close()
