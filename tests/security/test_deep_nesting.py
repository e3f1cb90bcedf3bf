"""Nesting too deep is a located error, never a RecursionError traceback (red-team X4, X5, D5): 500 nested
`<Inverter>` in a BT.CPP XML tree (or 50 000), a `json:` attribute value 100 000 lists deep, a model file's metadata
50 000 deep; and a flight log's line. The bounds leave room: a tree nested to the XML bound validates, runs
and converts to YAML and back."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import skills
from bt_runtime.cli.main import main
from bt_runtime.observe.replay import read_log
from bt_runtime.tree.btcpp_values import MAX_JSON_DEPTH
from bt_runtime.tree.btcpp_xml import MAX_DEPTH
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError, UserError
from tests.security.test_replay_input import END, START


def xml(tmp_path, inverters: int, leaf: str = "<AlwaysSuccess/>"):
    path = tmp_path / "deep.xml"
    path.write_text('<root BTCPP_format="4"><BehaviorTree ID="T">' + "<Inverter>" * inverters + leaf
                    + "</Inverter>" * inverters + "</BehaviorTree></root>")
    return path


def problems(path) -> str:
    started = time.monotonic()
    with pytest.raises(TreeError) as info:
        read_tree(path)
    assert time.monotonic() - started < 5.0
    return str(info.value)


@pytest.mark.parametrize("inverters", [MAX_DEPTH - 2, 1_200, 50_000])
def test_xml_nested_too_deep_is_a_located_error(tmp_path, inverters):
    message = problems(xml(tmp_path, inverters))
    assert message == f"{tmp_path / 'deep.xml'}:1:{44 + 10 * (MAX_DEPTH - 2) + 1}: nesting too deep (more than " \
                      f"{MAX_DEPTH} levels of elements)"   # at the first element past the bound


def test_a_tree_nested_to_the_bound_validates_runs_and_converts(tmp_path):
    path = xml(tmp_path, MAX_DEPTH - 3)   # <root>, <BehaviorTree>, the inverters and the leaf: MAX_DEPTH
    assert main(["validate", str(path)]) == 0
    assert main(["run", str(path), "--robot", "none"]) == 1   # an odd number of inverters: FAILURE
    assert main(["convert", str(path), "--to", "yaml", "--out", str(tmp_path / "deep.yaml")]) == 0
    assert main(["convert", str(tmp_path / "deep.yaml"), "--to", "xml", "--out", str(tmp_path / "back.xml")]) == 0


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 100_000])
def test_a_json_value_nested_too_deep_is_a_located_error(tmp_path, depth):
    path = xml(tmp_path, 1, '<Log message="json:' + "[" * depth + "]" * depth + '"/>')
    message = problems(path)
    assert f"{path}:1:55: malformed json: value 'json:[[[" in message and len(message) < 300
    assert message.endswith(f"...': nesting too deep (more than {MAX_JSON_DEPTH} levels of lists and mappings)")


def test_a_json_value_at_the_bound_is_read(tmp_path):
    value = '{&quot;a&quot;:' * (MAX_JSON_DEPTH - 1) + "[1]" + "}" * (MAX_JSON_DEPTH - 1)
    read_tree(xml(tmp_path, 1, f'<Log message="json:{value}"/>'))


def test_model_metadata_nested_too_deep_is_a_model_error(tmp_path):
    path = tmp_path / "deep_dmp.npz"
    np.savez(path, __meta__=np.array("[" * 50_000 + "]" * 50_000))
    with pytest.raises(skills.ModelError, match=r"deep_dmp.npz: corrupt metadata \(nesting too deep\)"):
        skills.load_model(path)


def test_a_flight_log_line_nested_too_deep_is_named_with_its_line(tmp_path):
    path = tmp_path / "run.jsonl"
    path.write_text(json.dumps(START) + "\n" + "[" * 100_000 + "]" * 100_000 + "\n" + json.dumps(END) + "\n")
    with pytest.raises(UserError, match=r"run.jsonl:2: not a flight-recorder record \(nesting too deep\)"):
        read_log(path)
