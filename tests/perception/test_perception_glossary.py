"""The object glossary: the default cell loads; each kind of mistake is one clear GlossaryError."""

import pytest
import yaml

from bt_runtime.util.errors import UserError
from perception import GlossaryError, load_glossary
from perception.glossary import DEFAULT_GLOSSARY


def test_default_cell():
    g = load_glossary()
    ids = {o.name: o.tag_id for o in g}
    assert ids == {"red_cube": 1, "green_cube": 2, "blue_cube": 3, "basket": 10, "tray": 11,
                   "bottle_a": 20, "bottle_b": 21, "glass": 30, "peg": 40, "hole_block": 41}   # the last two: scene_insert.xml
    cube = g.get("red_cube")
    assert (cube.marker_size, cube.width, cube.height) == (0.03, 0.04, 0.04)
    assert g.by_id(1) is cube and g.by_id(49) is None
    assert all(o.gripper_closing is None or 0 <= o.gripper_closing <= 850 for o in g)
    assert g.marker_sizes()[10] == g.get("basket").marker_size


def write(tmp_path, doc):
    path = tmp_path / "g.yaml"
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


def default_doc():
    return yaml.safe_load(DEFAULT_GLOSSARY.read_text())


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["objects"]["red_cube"].pop("tag_id"), "objects.red_cube: missing field(s) tag_id"),
    (lambda d: d["objects"]["red_cube"].update(tag_id=2), "objects.red_cube.tag_id: 2 is already the tag of 'green_cube'"),
    (lambda d: d["objects"]["glass"].update(tag_id=50), "objects.glass.tag_id: must be an integer 0..49"),
    (lambda d: d["objects"]["glass"].update(gripper_closing=900), "objects.glass.gripper_closing: must be an integer 0..850"),
    (lambda d: d["objects"]["tray"].update(marker_size=-0.05), "objects.tray.marker_size: must be a length"),
    (lambda d: d["objects"]["tray"].update(grasp_offset=[0, 0]), "objects.tray.grasp_offset: must be a list of 3"),
    (lambda d: d["objects"]["tray"].update(yaw_symmetry=70), "objects.tray.yaw_symmetry"),
    (lambda d: d["objects"]["glass"].update(tag_up=[0, 2, 0]), "objects.glass.tag_up: must be a unit vector"),
    (lambda d: d["objects"]["tray"].update(color="red"), "objects.tray: unknown field(s) color"),
    (lambda d: d.update(dictionary="DICT_9X9_1"), "dictionary: unknown ArUco dictionary 'DICT_9X9_1'"),
    (lambda d: d.update(objects={}), "non-empty 'objects'"),
])
def test_bad_glossaries(tmp_path, edit, message):
    doc = default_doc()
    edit(doc)
    with pytest.raises(GlossaryError) as err:
        load_glossary(write(tmp_path, doc))
    assert message in str(err.value)
    assert str(tmp_path / "g.yaml") in str(err.value)
    assert isinstance(err.value, UserError)


def test_unreadable_files(tmp_path):
    with pytest.raises(GlossaryError, match="glossary .*missing.yaml:1:1: cannot read file"):
        load_glossary(tmp_path / "missing.yaml")
    with pytest.raises(GlossaryError, match=r"g.yaml:\d+:\d+: YAML syntax error: did not find expected"):
        load_glossary(write(tmp_path, "objects:\n  a: [1, 2\n  b: 3\n"))
    bad = tmp_path / "g.yaml"
    bad.write_bytes(b"\xff\xfeobjects: {}")  # red-team C2: a UnicodeDecodeError traceback
    with pytest.raises(GlossaryError, match="g.yaml:1:1: cannot read file: 'utf-8' codec can't decode"):
        load_glossary(bad)


def test_an_object_named_twice_is_refused(tmp_path):
    """Red-team C3: the last of two entries of one name silently won."""
    with pytest.raises(GlossaryError, match=r"g.yaml:3:3: duplicate key 'cube' \(first at line 2\)"):
        load_glossary(write(tmp_path, "objects:\n  cube: {tag_id: 1}\n  cube: {tag_id: 2}\n"))


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(GlossaryError, match="unknown object 'purple_cube'.*red_cube"):
        load_glossary().get("purple_cube")


def test_a_top_must_be_narrower_and_lower_than_its_object():
    from perception.glossary import parse_glossary

    entry = {"tag_id": 1, "marker_size": 0.03, "height": 0.2, "width": 0.06}
    assert parse_glossary({"objects": {"b": {**entry, "top": [0.032, 0.03]}}}).get("b").top == (0.032, 0.03)
    with pytest.raises(GlossaryError, match=r"objects\.b\.top: must be \[width, height\] .* narrower than the object"):
        parse_glossary({"objects": {"b": {**entry, "top": [0.08, 0.03]}}})
