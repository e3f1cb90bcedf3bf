"""Free spots on a place target: inside its area, clear of what stands there and of the gripper's reach,
packed so that the objects that fit all find a place."""

import numpy as np
import pytest

from perception.glossary import load_glossary
from perception.placement import GRIPPER_REACH, Disc, footprint_radius, free_spots, on_area

CUBE = footprint_radius(0.04, 90)


def areas():
    glossary = load_glossary()
    return {name: glossary.get(name).place_area for name in ("tray", "basket")}


def local(spots, origin, yaw):
    c, s = np.cos(-yaw), np.sin(-yaw)
    d = np.asarray(spots) - origin
    return np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])


def test_footprints_cover_any_yaw():
    assert footprint_radius(0.04, 90) == pytest.approx(0.02 * np.sqrt(2))
    assert footprint_radius(0.06, 360) == pytest.approx(0.03)


@pytest.mark.parametrize("target", ["tray", "basket"])
@pytest.mark.parametrize("yaw", [0.0, 0.4])
def test_three_cubes_fit_each_target_inside_its_area_and_apart(target, yaw):
    area, origin = areas()[target], np.array([0.5, -0.1])
    spots = free_spots(area, origin, yaw, [], CUBE, count=10)
    assert len(spots) >= 3
    x0, x1, y0, y1 = area
    p = local(spots, origin, yaw)
    assert np.all((p[:, 0] - CUBE >= x0) & (p[:, 0] + CUBE <= x1) & (p[:, 1] - CUBE >= y0) & (p[:, 1] + CUBE <= y1))
    gaps = np.linalg.norm(np.asarray(spots)[:, None] - np.asarray(spots)[None], axis=2)
    assert gaps[np.triu_indices(len(spots), 1)].min() >= CUBE + GRIPPER_REACH


def test_one_spot_at_a_time_avoids_what_is_already_there():
    """The way a tree fills a target: one spot, an object put there (and seen), the next spot."""
    area, origin = areas()["basket"], (0.47, 0.30)
    packed = free_spots(area, origin, 0.0, [], CUBE, count=10)
    seen: list[Disc] = []
    for _ in packed:
        spot = free_spots(area, origin, 0.0, seen, CUBE)
        for other in seen:
            assert np.hypot(spot[0][0] - other.x, spot[0][1] - other.y) >= CUBE + GRIPPER_REACH
        seen.append(Disc(*spot[0], CUBE))
    assert len(seen) >= 3


def test_with_no_room_for_the_fingers_the_spot_farthest_from_the_others():
    """Level 2, seed 4005: the basket's first two cubes seen 1.5 and 2.5 cm off the spots they were put at
    (the second in its middle) left no spot with the fingers' reach clear of them: the third goes where it
    stays farthest from them, its footprint clear, the opening fingers nudging a neighbour at most."""
    area, origin = areas()["basket"], (0.522, 0.273)
    seen = [Disc(0.475, 0.224, CUBE), Disc(0.522, 0.281, CUBE)]
    (spot,) = free_spots(area, origin, 0.0, seen, CUBE)
    gaps = [np.hypot(spot[0] - d.x, spot[1] - d.y) for d in seen]
    assert 2 * CUBE < min(gaps) < CUBE + GRIPPER_REACH
    assert min(gaps) > 0.07   # the basket's corner farthest from both (the middle cube 78 mm away)


def test_a_full_or_blocked_target_has_no_spot():
    area = areas()["tray"]
    big = Disc(0.5, -0.1, 0.2)   # something covering the whole tray
    assert free_spots(area, (0.5, -0.1), 0.0, [big], CUBE) == []
    assert free_spots((0.0, 0.03, 0.0, 0.03), (0.0, 0.0), 0.0, [], CUBE) == []   # smaller than a cube
    # an object beside the target changes nothing on it
    assert free_spots(area, (0.5, -0.1), 0.0, [Disc(0.9, 0.4, 0.05)], CUBE) == free_spots(area, (0.5, -0.1), 0.0, [], CUBE)


def test_only_what_reaches_into_the_area_is_on_it():
    """What a 'no room' failure names: the cube in the basket (turned 90 deg), not the glass beside it."""
    area = areas()["basket"]   # x +-0.095, y +-0.07 of the basket's frame: along the base's y once turned
    assert on_area(area, (0.47, 0.30), np.pi / 2, Disc(0.52, 0.38, CUBE))
    assert on_area(area, (0.47, 0.30), np.pi / 2, Disc(0.47 + 0.07 + 0.02, 0.30, CUBE))   # its edge reaches in
    assert not on_area(area, (0.47, 0.30), np.pi / 2, Disc(0.47, 0.30 - 0.095 - 0.05, 0.035))
