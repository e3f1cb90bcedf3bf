"""The nodes that check a place with the camera: ObjectAt with `upright` tells a fallen bottle from a
standing one and names the cause; ObjectIn accepts an object anywhere inside its target's place area."""

import numpy as np
import pytest
from py_trees.common import Status

from bt_runtime.backend import Backend
from bt_runtime.context import Context
from bt_runtime.loader import load_tree
from perception import load_glossary
from perception.objects import TrackedObject
from perception.service import VisionError


class Seen:
    """A vision service that sees the objects it is given (name -> (position, yaw, tilt))."""

    def __init__(self, objects: dict):
        self.glossary = load_glossary()
        self.seen = objects

    def locate(self, name: str, max_age: float | None = None) -> TrackedObject:
        if name not in self.seen:
            raise VisionError(f"{name} not seen")
        position, yaw, tilt = self.seen[name]
        p = np.asarray(position, float)
        return TrackedObject(name, self.glossary.get(name).tag_id, p, yaw, 0.0, 1.0, p, tilt=tilt)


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
