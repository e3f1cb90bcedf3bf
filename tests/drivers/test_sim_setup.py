"""The simulated cell arranges a tree's `setup:` before the first tick (its containers start closed), and
its capping station closes one mid-task (`CapContainer`); a backend without one refuses such a tree before
its first tick."""

from __future__ import annotations

import pytest

from bt_runtime.cli.main import main
from bt_runtime.core.backend import arrange_cell, make_backend
from bt_runtime.util.errors import UserError


@pytest.fixture
def backend():
    made = make_backend("sim", {"seed": 0, "headless": True})
    yield made
    made.close()


def test_setup_opens_and_closes_the_cells_containers(backend):
    cell = backend.services["sim"]
    assert all(cell.is_capped(c) for c in ("bottle_a", "bottle_b", "glass"))   # the scene's start
    arrange_cell(backend, {"open": ["glass", "bottle_b"]}, "t.yaml")
    assert (cell.is_capped("bottle_a"), cell.is_capped("bottle_b"), cell.is_capped("glass")) == (True, False, False)
    arrange_cell(backend, {"closed": ["glass"]}, "t.yaml")
    assert cell.is_capped("glass") and not cell.is_capped("bottle_b")
    with pytest.raises(UserError, match="t.yaml: cannot arrange the cell: setup.open: 'red_cube' has no cap or lid"):
        arrange_cell(backend, {"open": ["red_cube"]}, "t.yaml")


TREE = """\
version: 2
name: caps
setup:
  open: [glass]
root:
  Sequence:
    children:
      - Wait: {seconds: 0.2}
      - CapContainer: {container: glass}
"""


def test_a_tree_caps_the_glass_it_found_open_in_simulation_and_is_refused_on_a_backend_without_a_station(
        tmp_path, capsys):
    path = tmp_path / "caps.yaml"
    path.write_text(TREE)
    assert main(["run", str(path), "--robot", "sim", "--log", str(tmp_path / "log.jsonl")]) == 0
    log = (tmp_path / "log.jsonl").read_text()
    assert "glass capped" in log
    capsys.readouterr()
    assert main(["run", str(path), "--robot", "none"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:9:9: CapContainer needs a service 'capping_station' (a capping station: the simulated cell " \
           "has one" in err


def test_capping_something_without_a_cap_fails_the_node_naming_it(tmp_path, capsys):
    path = tmp_path / "vase.yaml"
    path.write_text(TREE.replace("container: glass}", "container: red_cube}"))
    assert main(["run", str(path), "--robot", "sim"]) == 1
    assert "'red_cube' has no cap or lid (containers: bottle_a, bottle_b, glass)" in capsys.readouterr().err
