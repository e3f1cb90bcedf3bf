"""The cell's named places: the simulated cell's scene sites, a real cell's --places file, and trees
whose poses name a place (trees/handover.yaml's `handover: {place: human}`)."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime import Context
from bt_runtime.core.backend import Backend, make_backend
from bt_runtime.tree.loader import build_tree, check_entries
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError, UserError
from drivers.places import CellPlaces, provide, read_places

TREES = Path(__file__).parents[2] / "trees"
HANDOVER_RPY = [-75, -90, 0]   # the person at the table's left side: a side grasp along yaw 105 deg


@pytest.fixture(scope="module")
def sim():
    backend = make_backend("sim", {"seed": 1})
    yield backend
    backend.close()


def _turn_deg(a, b) -> float:
    return float(np.degrees((Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()))


def test_the_simulated_cell_names_its_world_sites_not_those_on_objects(sim):
    places = sim.services["places"]
    assert "human" in places.names() and not any("spout" in name for name in places.names())
    human = places.place("human")
    assert np.allclose(human["position"], [0.30, 0.35, 0.36], atol=1e-6)
    assert _turn_deg(human["orientation"], Rotation.from_euler("xyz", HANDOVER_RPY, degrees=True).as_quat()) < 0.05
    assert places.place("nowhere") is None


def test_a_handover_tree_moves_to_the_cell_s_place(sim):
    doc = read_tree(TREES / "handover.yaml")
    assert doc.poses["handover"].written == {"place": "human"}
    tree = build_tree(doc, {}, Context(clock=sim.clock, services=sim.services, seed=1))
    (to_person,) = [n for n in tree.root.iterate() if n.name == "to the person"]
    assert to_person.args.params["pose"].poses["handover"] == sim.services["places"].place("human")


def test_a_backend_with_an_arm_and_no_places_is_refused_before_the_first_tick(sim):
    doc = read_tree(TREES / "handover.yaml")
    services = {k: v for k, v in sim.services.items() if k != "places"}
    with pytest.raises(TreeError) as err:
        build_tree(doc, {}, Context(clock=sim.clock, services=services))
    assert "handover.yaml:" in str(err.value) and "place 'human'" in str(err.value) and "--places FILE" in str(err.value)
    check_entries(doc, {})   # a check before any backend starts does not need the places


def test_a_place_the_cell_does_not_have_is_refused_naming_those_it_has(sim, tmp_path):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 2\nposes:\n  spot: {place: humann}\nroot:\n  MoveTo: {pose: spot}\n")
    with pytest.raises(TreeError, match=r"t.yaml:3:3: pose 'spot': the cell has no place 'humann' \(did you mean 'human'\?\)"):
        build_tree(read_tree(tree), {}, Context(clock=sim.clock, services=sim.services))


@pytest.mark.parametrize("written, problem", [
    ("{place: human, position: [0, 0, 0]}", "written {place: NAME} alone"),
    ("{place: [1]}", "'place' must name a place"),
])
def test_a_malformed_place_pose_is_a_validation_error(tmp_path, written, problem):
    tree = tmp_path / "t.yaml"
    tree.write_text(f"version: 2\nposes:\n  spot: {written}\nroot:\n  MoveTo: {{pose: spot}}\n")
    with pytest.raises(TreeError, match=problem):
        read_tree(tree)


def test_a_places_file_adds_to_and_moves_the_simulated_cell_s_places(tmp_path):
    path = tmp_path / "cell.yaml"
    path.write_text("places:\n  human: {position: [0.3, 0.3, 0.4], rpy_deg: [-75, -90, 0]}\n"
                    "  bin: {position: [0.2, -0.3, 0.3], orientation: [1, 0, 0, 0]}\n")
    backend = Backend(services={"places": CellPlaces({"human": {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]},
                                                      "door": {"position": [1, 0, 0], "orientation": [0, 0, 0, 1]}})})
    provide(backend, {"places": str(path)})
    places = backend.services["places"]
    assert places.names() == ["bin", "door", "human"]
    assert places.place("human")["position"] == [0.3, 0.3, 0.4]
    assert _turn_deg(places.place("human")["orientation"],
                     Rotation.from_euler("xyz", HANDOVER_RPY, degrees=True).as_quat()) < 1e-6


@pytest.mark.parametrize("text, problem", [
    ("human: {position: [0, 0, 0]}\n", "a places file is a mapping with one key"),
    ("places:\n  human: {position: [0.3, 0.3]}\n", r"cell.yaml:2:10: place 'human': 'position' must be 3 numbers"),
    ("places:\n  human: {position: [0.3, 0.3, 0.4]}\n", "needs its orientation"),
    ("places:\n  hu man: {position: [0, 0, 0], rpy_deg: [0, 0, 0]}\n", "must be a word"),
    ("places: [\n", "YAML syntax error"),
])
def test_a_bad_places_file_is_one_message_naming_the_file(tmp_path, text, problem):
    path = tmp_path / "cell.yaml"
    path.write_text(text)
    with pytest.raises(UserError, match=problem) as err:
        read_places(path)
    assert "cell.yaml" in str(err.value)
