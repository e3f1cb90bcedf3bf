"""Objects chosen by their glossary attributes (kind, colour) rather than by name."""

from __future__ import annotations

import pytest
from py_trees.common import Status
from test_vision_bus_nodes import run
from test_vision_bus_remote import record

from bt_runtime.bus.session import LocalBus
from perception import load_glossary
from perception.glossary import GlossaryError, parse_glossary

SEEN = {"red_cube": [0.30, -0.15, 0.02], "blue_cube": [0.35, 0.0, 0.02], "bottle_a": [0.4, 0.2, 0.1],
        "glass": [0.45, 0.1, 0.05]}


def seen(now: float) -> list[dict]:
    return [record(name, p, now + 40) for name, p in SEEN.items()]


def detect(tmp_path, **params):
    """Run one DetectObjects with `params` against a bus that keeps publishing the objects of SEEN."""
    args = ", ".join(f"{k}: {v}" for k, v in params.items())
    tree = f"version: 1\nroot:\n  DetectObjects: {{name: detect, out: \"{{seen}}\", settle: 0.2, {args}}}\n"
    return run(tmp_path, LocalBus(), publish_until=99, tree=tree, objects=seen, time_limit=2)


@pytest.mark.parametrize("params, names", [
    ({"kind": "cube"}, ["red_cube", "blue_cube"]),
    ({"kind": "cube", "colour": "blue"}, ["blue_cube"]),
    ({"colour": "green"}, []),   # a green cube exists in the glossary but is not on the table
    ({"kind": "bottle"}, ["bottle_a"]),
])
def test_detect_objects_keeps_the_seen_objects_of_the_kind_and_colour_asked(tmp_path, params, names):
    tree, result = detect(tmp_path, **params)
    assert result.status == Status.SUCCESS
    assert tree.blackboard.get("/seen") == names


def test_a_kind_the_glossary_does_not_have_fails_the_node_naming_the_kinds_it_has(tmp_path):
    tree, result = detect(tmp_path, kind="cubes")
    assert result.status == Status.FAILURE
    (node,) = [n for n in tree.root.iterate() if n.name == "detect"]
    assert "no object of kind 'cubes'" in node.feedback_message
    assert "did you mean 'cube'" in node.feedback_message and "bottle" in node.feedback_message


def test_the_glossary_refuses_an_attribute_that_is_not_a_word():
    doc = {"objects": {"cup": {"tag_id": 1, "marker_size": 0.03, "height": 0.1, "width": 0.05, "kind": ["cup"]}}}
    with pytest.raises(GlossaryError, match=r"cup\.kind: must be a word"):
        parse_glossary(doc, "g.yaml")


def test_every_object_of_the_default_glossary_has_a_kind():
    assert all(spec.kind for spec in load_glossary())
