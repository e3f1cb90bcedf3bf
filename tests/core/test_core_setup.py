"""A tree's `setup:` (the cell it assumes at its start) is checked with its lines, arranged by a backend
that can (the simulated cell: tests/drivers/test_sim_setup.py) and printed for the person where none
does."""

from __future__ import annotations

import textwrap

import jsonschema
import pytest
import yaml

from bt_runtime.cli.main import main
from bt_runtime.core.backend import Backend, arrange_cell
from bt_runtime.tree.schema import json_schema
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError, UserError

TREE = "version: 2\nname: t\n{setup}root: Success\n"


def write(tmp_path, setup: str, name: str = "t.yaml"):
    path = tmp_path / name
    path.write_text(TREE.format(setup=textwrap.dedent(setup)))
    return path


def test_setup_is_read_as_state_to_objects(tmp_path):
    doc = read_tree(write(tmp_path, "setup:\n  open: [bottle_a, glass]\n  closed: [bottle_b]\n"))
    assert doc.setup == {"open": ["bottle_a", "glass"], "closed": ["bottle_b"]}
    assert read_tree(write(tmp_path, "", "none.yaml")).setup == {}


@pytest.mark.parametrize("setup, problem", [
    ("setup:\n  opne: [glass]\n", "4:3: setup: unknown state 'opne' (did you mean 'open'?) (states: open, closed)"),
    ("setup:\n  open: glass\n", "4:9: setup.open must be a non-empty list of object names"),
    ("setup:\n  open: []\n", "4:9: setup.open must be a non-empty list of object names"),
    ("setup: [glass]\n", "3:8: 'setup' must be a mapping of state: [objects]"),
    ("setup:\n  open: [glass]\n  closed: [glass]\n", "4:3: setup: glass both open and closed"),
])
def test_a_bad_setup_is_refused_with_its_line(tmp_path, setup, problem):
    path = write(tmp_path, setup)
    with pytest.raises(TreeError) as err:
        read_tree(path)
    assert f"{path}:{problem}" in str(err.value)


def test_an_included_files_setup_is_its_own_runs_not_the_includers(tmp_path):
    write(tmp_path, "setup:\n  open: [glass]\n", "lib.yaml")
    main_file = tmp_path / "main.yaml"
    main_file.write_text("version: 2\nname: main\ninclude: [lib.yaml]\nroot: Success\n")
    assert read_tree(main_file).setup == {}
    assert read_tree(tmp_path / "lib.yaml").setup == {"open": ["glass"]}


class Refusing:
    def arrange(self, setup):
        raise ValueError("setup.open: 'vase' has no cap or lid")


def test_a_backend_without_a_setup_service_leaves_a_notice_and_one_that_refuses_names_the_file():
    assert arrange_cell(Backend(), {}, "t.yaml") is None
    notice = arrange_cell(Backend(), {"open": ["bottle_a", "glass"], "closed": ["bottle_b"]}, "t.yaml")
    assert notice == ("t.yaml assumes at its start: bottle_a, glass open; bottle_b closed; this backend does not "
                      "arrange it: check the cell")
    with pytest.raises(UserError, match=r"^t.yaml: cannot arrange the cell: setup.open: 'vase' has no cap or lid$"):
        arrange_cell(Backend(services={"setup": Refusing()}), {"open": ["vase"]}, "t.yaml")


def test_run_prints_the_assumed_cell_before_the_first_tick_where_nothing_arranges_it(tmp_path, capsys):
    path = write(tmp_path, "setup:\n  open: [glass]\n")
    assert main(["run", str(path), "--robot", "none"]) == 0
    err = capsys.readouterr().err
    assert f"{path} assumes at its start: glass open; this backend does not arrange it: check the cell" in err
    assert err.index("assumes at its start") < err.index("SUCCESS")


def test_the_schema_knows_setup():
    schema = json_schema()
    jsonschema.validate(yaml.safe_load(TREE.format(setup="setup: {open: [glass]}\n")), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(yaml.safe_load(TREE.format(setup="setup: {opne: [glass]}\n")), schema)
