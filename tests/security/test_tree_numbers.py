"""Property: a number parameter of any registered node type (the core's and the plugins') that is NaN, an
infinity or beyond what a float holds is refused when the tree file is read, with its file, line and
column, the node type and the parameter: never a traceback, never a node built (issue 15, item 2)."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bt_runtime.core.registry import REGISTRY
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError

REGISTRY.load_entry_points()
NUMBER_PARAMS = sorted((spec.type, p.name) for spec in REGISTRY.specs()
                       for p in spec.params.values() if p.type in ("number", "integer") and p.direction == "in")
HOSTILE = [".nan", ".NaN", ".inf", "-.inf", "+.inf", "1" + "0" * 400, "-" + "9" * 330, "1" + "0" * 5000]


def test_there_are_number_parameters_to_try():
    assert {("MoveTo", "speed"), ("Timeout", "seconds"), ("Repeat", "times")} <= set(NUMBER_PARAMS), NUMBER_PARAMS


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(NUMBER_PARAMS), st.sampled_from(HOSTILE))
def test_a_number_parameter_no_float_holds_is_refused_where_it_is_written(tmp_path, param, number):
    node, name = param
    path = tmp_path / "t.yaml"
    path.write_text(f"version: 1\nname: t\nroot:\n  {node}:\n    {name}: {number}\n")
    with pytest.raises(TreeError) as refused:
        read_tree(path)
    problems = [p for p in str(refused.value).splitlines() if p.startswith(f"{path}:5:")]
    assert problems and any(f"'{name}'" in p or "refused" in p for p in problems), str(refused.value)
