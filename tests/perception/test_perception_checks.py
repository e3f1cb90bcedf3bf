"""The nodes that plan and check a place with the camera: ObjectAt with `upright` tells a fallen bottle from
a standing one and names the cause; ObjectIn accepts an object anywhere inside its target's place area;
FreeSpot and ObjectIn trust only a level sighting of the target; FreeSpot keeps clear of what it saw there
earlier, an ambiguous sighting included."""

import numpy as np
import pytest
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.core.backend import Backend
from bt_runtime.core.context import Context
from bt_runtime.tree.loader import load_tree
from perception import load_glossary
from perception.objects import TrackedObject
from perception.service import VisionError


class Seen:
    """A vision service that sees the objects it is given (name -> (position, yaw, tilt[, age s[, candidates]]));
    an object with candidates is ambiguous (seen at those places at once)."""

    def __init__(self, objects: dict):
        self.glossary = load_glossary()
        self.seen = objects

    def _tracked(self, name: str) -> TrackedObject:
        entry = self.seen[name]
        position, yaw, tilt, age, candidates = (*entry, *(0.0, [])[len(entry) - 3:])
        p = np.asarray(position, float)
        return TrackedObject(name, self.glossary.get(name).tag_id, p, yaw, -age, 1.0, p, tilt=tilt,
                             ambiguous=bool(candidates), candidates=[np.asarray(c, float) for c in candidates])

    def locate(self, name: str, max_age: float | None = None) -> TrackedObject:
        if name not in self.seen or (max_age is not None and self._tracked(name).age(0.0) > max_age):
            raise VisionError(f"{name} not seen")
        return self._tracked(name)

    def objects(self, max_age: float | None = None) -> list[TrackedObject]:
        return [o for o in map(self._tracked, self.seen) if max_age is None or o.age(0.0) <= max_age]


def run(tmp_path, node: str, objects: dict):
    backend = Backend(services={"vision": Seen(objects)})
    path = tmp_path / "tree.yaml"
    path.write_text(f"version: 1\nroot:\n  {node}\n")
    tree = load_tree(path, {}, Context(backend.clock, backend.services, 0))
    for _ in range(5):
        tree.tick()
        if tree.root.status != Status.RUNNING:
            break
        backend.clock.wait(0.1)
    return tree.root


STANDS = "ObjectAt: {object: bottle_a, at: {position: [0.2, 0.0, 0.09]}, offset: [0.0, 0.01, 0.0], upright: 15, settle: 0}"


def test_a_standing_bottle_where_it_was_put_passes(tmp_path):
    assert run(tmp_path, STANDS, {"bottle_a": ([0.205, 0.02, 0.09], 0.0, 3.0)}).status == Status.SUCCESS


def test_a_fallen_bottle_fails_with_its_tilt(tmp_path):
    root = run(tmp_path, STANDS, {"bottle_a": ([0.205, 0.02, 0.03], 0.0, 88.0)})
    assert root.status == Status.FAILURE
    assert "bottle_a fell over: its tags show it tilted 88 deg" in root.feedback_message


def test_a_bottle_off_its_spot_fails_with_the_distance(tmp_path):
    root = run(tmp_path, STANDS, {"bottle_a": ([0.2, 0.07, 0.09], 0.0, 0.0)})
    assert root.status == Status.FAILURE and "60 mm from [0.2, 0.01, 0.09]" in root.feedback_message


IN_HOLE = ("ObjectAt: {object: peg, at: {position: [0.26, -0.15, 0.03]}, offset: [0.0, 0.0, 0.015], tolerance: 0.006, "
           "height_tolerance: 0.01, upright: 10, settle: 0}")


@pytest.mark.parametrize("z, ok", [(0.045, True), (0.052, True), (0.071, False), (0.033, False)])
def test_with_a_height_tolerance_a_peg_resting_on_the_chamfer_is_not_in_the_hole(tmp_path, z, ok):
    root = run(tmp_path, IN_HOLE, {"peg": ([0.262, -0.149, z], 0.0, 2.0)})
    assert (root.status == Status.SUCCESS) == ok
    if not ok:
        assert f"peg not at the height it was put: seen at [0.262, -0.149, {z}], {1000 * (z - 0.045):+.0f} mm from " \
               "0.045 m (tolerance 10 mm)" in root.feedback_message
    without = IN_HOLE.replace("height_tolerance: 0.01, ", "")
    assert run(tmp_path, without, {"peg": ([0.262, -0.149, z], 0.0, 2.0)}).status == Status.SUCCESS  # height not compared


def test_without_at_only_standing_is_checked(tmp_path):
    node = "ObjectAt: {object: bottle_a, upright: 15, settle: 0}"
    assert run(tmp_path, node, {"bottle_a": ([0.5, 0.3, 0.09], 0.0, 1.0)}).status == Status.SUCCESS
    assert run(tmp_path, node, {}).feedback_message == "bottle_a not seen standing: bottle_a not seen"


@pytest.mark.parametrize("cube, inside", [([0.47, 0.30, 0.02], True), ([0.53, 0.38, 0.02], True),
                                          ([0.47, 0.40, 0.02], False), ([0.60, 0.30, 0.02], False)])
def test_object_in_accepts_anywhere_in_the_place_area(tmp_path, cube, inside):
    # the basket at (0.47, 0.30) turned 90 deg: its place area's x (+-0.095) runs along the base's y
    seen = {"basket": ([0.47, 0.30, 0.04], np.pi / 2, 0.0), "red_cube": (cube, 0.0, 0.0)}
    root = run(tmp_path, "ObjectIn: {object: red_cube, target: basket, settle: 0}", seen)
    assert (root.status == Status.SUCCESS) == inside
    if not inside:
        assert "outside its place area [-0.095, 0.095, -0.07, 0.07]" in root.feedback_message


BASKET = ([0.47, 0.30, 0.04], 0.0, 1.0)
SPOT = "FreeSpot: {target: basket, object: blue_cube, out: '{spot}', settle: 0}"


def test_free_spot_does_not_trust_a_tilted_sighting_of_the_target(tmp_path):
    # a 30 mm tag seen from afar also fits a mirrored tilt: the basket 9 cm up, turned 14 deg, tilted 48 deg
    root = run(tmp_path, SPOT, {"basket": ([0.465, 0.297, 0.133], -0.25, 48.0)})
    assert root.status == Status.FAILURE
    assert "basket's tags show it tilted 48 deg (a place target stands level: at most 10 allowed)" in root.feedback_message
    assert run(tmp_path, SPOT, {"basket": BASKET}).status == Status.SUCCESS


def test_object_in_does_not_trust_a_tilted_sighting_of_the_target(tmp_path):
    seen = {"basket": ([0.465, 0.297, 0.133], -0.25, 48.0), "red_cube": ([0.47, 0.30, 0.02], 0.0, 0.0)}
    root = run(tmp_path, "ObjectIn: {object: red_cube, target: basket, settle: 0}", seen)
    assert root.status == Status.FAILURE and "basket's tags show it tilted 48 deg" in root.feedback_message


def free_spot(tmp_path, objects: dict) -> np.ndarray:
    """The spot FreeSpot writes for a blue cube in the basket, seeing `objects` beside it."""
    backend = Backend(services={"vision": Seen({"basket": BASKET, **objects})})
    path = tmp_path / "spot.yaml"
    path.write_text(f"version: 1\nroot:\n  {SPOT}\n")
    tree = load_tree(path, {}, Context(backend.clock, backend.services, 0))
    tree.tick()
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
    return np.array(tree.root.feedback_message.split("goes to ")[1].split(" on")[0].strip("[]").split(", "), float)


def test_free_spot_keeps_clear_of_a_cube_seen_there_a_while_ago(tmp_path):
    # the basket's walls hide a cube put in its corner from the table view; it was seen when it was checked
    empty = free_spot(tmp_path, {})
    cube_there = {"red_cube": ([*empty, 0.025], 0.0, 0.0, 30.0)}
    assert np.linalg.norm(free_spot(tmp_path, cube_there) - empty) > 0.08


def test_free_spot_keeps_clear_of_an_ambiguous_cube_where_it_was_last_seen_unambiguously(tmp_path):
    # its tag seen at two places at once (a side face half behind the basket's wall gives a wrong pose)
    empty = free_spot(tmp_path, {})
    ambiguous = {"green_cube": ([*empty, 0.025], 0.0, 0.0, 0.0, [[*empty, 0.025], [0.50, 0.31, 0.006]])}
    assert np.linalg.norm(free_spot(tmp_path, ambiguous) - empty) > 0.08


def test_a_top_grasp_opens_its_fingers_clear_of_the_next_cube():
    """Level 2, seed 4016: the fingers of the grasp nearest the wrist's yaw opened along the line to a cube
    8 cm away and came 2.9 mm from its corner; the grasp takes the next pair of faces, the wrist turned least."""
    from perception.nodes import FINGER_ROOM, finger_room, grasp_pose
    from perception.placement import Disc

    glossary = load_glossary()
    spec = glossary.get("green_cube")
    green = TrackedObject("green_cube", spec.tag_id, np.array([0.449, -0.348, 0.02]), np.radians(15), 0.0, 1.0,
                          np.array([0.449, -0.348, 0.02]))
    blue = Disc(0.369, -0.348, 0.02 * np.sqrt(2))

    def yaw(pose):
        return (Rotation.from_quat(pose["orientation"]) * Rotation.from_quat([1.0, 0.0, 0.0, 0.0]).inv()).as_euler("xyz")[2]

    alone = yaw(grasp_pose(green, spec, "top", tcp_yaw=np.radians(100)))
    assert finger_room(green.position, alone, [blue]) < 0.01   # the fingers along the line to the blue cube
    beside = yaw(grasp_pose(green, spec, "top", tcp_yaw=np.radians(100), others=[blue]))
    assert finger_room(green.position, beside, [blue]) >= FINGER_ROOM
    assert abs(np.degrees(beside - alone)) == pytest.approx(90, abs=1e-6)
