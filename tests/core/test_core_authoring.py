"""Tree authoring: Switch, TryCatch, named poses, port choices, `{key}` inside strings, shared data."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import build, events, tick, tree_file
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError

TREES = Path(__file__).resolve().parents[2] / "trees"


def problems(tmp_path, body: str) -> list[str]:
    with pytest.raises(TreeError) as err:
        read_tree(tree_file(tmp_path, body))
    return err.value.problems


SWITCH = """
    blackboard: {view: b}
    root:
      Switch:
        variable: "{view}"
        cases:
          a: {Scripted: {name: a}}
          b: {Scripted: {name: b, script: [RUNNING, SUCCESS]}}
"""


def test_switch_runs_only_the_chosen_case_and_holds_the_route_until_it_ends(tmp_path):
    tree = build(tmp_path, SWITCH)
    assert tick(tree) == Status.RUNNING
    tree.blackboard.set("/view", "a")  # read when the Switch started: the running case goes on
    assert tick(tree) == Status.SUCCESS
    assert events("init", "a") == [] and len(events("tick", "b")) == 2
    assert tree.root.children[0].status == Status.INVALID  # the case not taken is idle, not failed
    assert not [n.name for n in tree.root.iterate() if n.status == Status.FAILURE]  # monitors show no red
    assert tick(tree) == Status.SUCCESS and len(events("tick", "a")) == 1  # a new start reads again


def test_switch_default_and_no_case(tmp_path):
    tree = build(tmp_path, SWITCH.replace("{view: b}", "{view: c}") + "        default: {Scripted: {name: d}}\n")
    assert tick(tree) == Status.SUCCESS and len(events("tick", "d")) == 1
    assert tree.root.feedback_message == "default ('c')"
    tree = build(tmp_path, SWITCH.replace("{view: b}", "{view: 3}"))
    assert tick(tree) == Status.FAILURE and tree.root.feedback_message == "no case for 3 (cases: a, b)"
    assert events("init") == []


TRY = """
    root:
      Fallback:   # memory false: re-ticks its first child every tick, as the old give-up idiom did
        children:
          - TryCatch:
              try:
                - Scripted: {name: first}
                - Retry: {attempts: 2, child: {Scripted: {name: attempt, script: [FAILURE]}}}
              catch: {Scripted: {name: clean up, script: [RUNNING, RUNNING, CATCH]}}
          - Scripted: {name: after}
"""


def test_try_catch_runs_the_catch_to_its_end_then_fails_with_the_cause(tmp_path):
    tree = build(tmp_path, TRY.replace("CATCH", "SUCCESS"))
    statuses = [tick(tree) for _ in range(4)]  # Retry: RUNNING after the first failure, FAILURE after the second
    assert statuses == [Status.RUNNING] * 3 + [Status.SUCCESS]  # the Fallback's second child won
    assert len(events("init", "first")) == 1 and len(events("tick", "attempt")) == 2  # not restarted
    assert len(events("tick", "clean up")) == 3 and len(events("tick", "after")) == 1
    try_catch = tree.root.children[0]
    assert try_catch.status == Status.FAILURE and try_catch.feedback_message == "attempt"


def test_try_catch_reports_a_failing_catch_and_skips_it_on_success(tmp_path):
    tree = build(tmp_path, TRY.replace("CATCH", "FAILURE"))
    tick(tree, 4)
    assert tree.root.children[0].feedback_message == "attempt; the catch failed too: clean up"
    tree = build(tmp_path, TRY.replace("script: [FAILURE]", "script: [SUCCESS]"))
    assert tick(tree) == Status.SUCCESS and events("init", "clean up") == []


# The quaternions (xyzw) the trees wrote before they named their poses in rpy degrees.
OLD_ORIENTATIONS = {
    "home": [1.0, 0.0, 0.0, 0.0], "high": [1.0, 0.0, 0.0, 0.0], "look_cubes": [0.7071, 0.7071, 0.0, 0.0],  # turned a half turn about the tool axis since
    "look_table": [0.683, 0.683, 0.183, 0.183], "look_drinks": [0.7792, 0.3228, -0.2056, -0.4964],
    "look_glass": [0.8754, -0.2346, 0.1094, -0.4082], "look_drinks_side": [0.9063, 0.0, 0.0, -0.4226],
}


def test_named_poses_in_rpy_degrees_are_the_quaternions_the_trees_used():
    poses = read_tree(TREES / "common.yaml").poses
    for name, old in OLD_ORIENTATIONS.items():
        assert "rpy_deg" in poses[name].written
        new = np.asarray(poses[name].value["orientation"])
        new = new if np.dot(new, old) >= 0 else -new  # q and -q are the same rotation
        assert np.allclose(new, old, atol=1e-4), (name, new, old)
        angle = (Rotation.from_quat(new).inv() * Rotation.from_quat(old)).magnitude()
        assert angle < 2e-4, name
    # the convention is the xArm's: extrinsic x-y-z; intrinsic or scalar-first would give other rotations
    rpy = poses["look_drinks"].written["rpy_deg"]
    assert not np.allclose(Rotation.from_euler("XYZ", rpy, degrees=True).as_quat(), poses["look_drinks"].value["orientation"],
                           atol=1e-2)


POSE_NAMES = """
    poses:
      up: {position: [0.1, 0.2, 0.3], rpy_deg: [180, 0, 0]}
    blackboard: {where: up}
    root:
      Sequence:
        children:
          - StorePose: {pose: up, out: "{a}"}
          - StorePose: {pose: "{where}", out: "{b}"}
          - StorePose: {pose: {position: [0, 0, 0], orientation: [0, 0, 0, 1]}, out: "{c}"}
          - SetBlackboard: {key: nowhere, value: upp}
          - StorePose: {pose: "{nowhere}", out: "{d}"}
"""


def test_pose_parameters_take_names_literals_and_entries_holding_names(tmp_path):
    tree = build(tmp_path, POSE_NAMES)
    assert tick(tree) == Status.FAILURE
    board = tree.blackboard
    assert board.get("/a") == board.get("/b") == {"position": [0.1, 0.2, 0.3], "orientation": [1.0, 0.0, 0.0, 0.0]}
    assert board.get("/c") == {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]}
    assert "'upp' is not a pose name (did you mean 'up'?)" in tree.root.children[4].feedback_message
    # the same name as a default, known before the run: refused when the file is read
    [problem] = problems(tmp_path, POSE_NAMES.replace("{where: up}", "{where: upp}"))
    assert problem.endswith("11:9: StorePose: 'upp' is not a pose name (did you mean 'up'?), read from {where} "
                            f"(the tree's blackboard default at {tmp_path / 'tree.yaml'}:6:14)")


def test_bad_poses_are_reported_with_their_place(tmp_path):
    found = problems(tmp_path, """
        poses:
          a: {position: [0, 0, 0], rpy_deg: [0, 0], orientation: [0, 0, 0, 1]}
          b: {position: [0, 0, 0], orientation: [0, 0, 0, 2]}
          c: {position: [0, 0, 0], rpy: [0, 0, 0]}
          home: {position: [0, 0, 0]}
        root: {StorePose: {pose: hom, out: "{x}"}}
    """)
    assert [p.split(":", 1)[1] for p in found] == [
        "5:6: pose 'a': give one of 'orientation' and 'rpy_deg'",
        "6:6: pose 'b': 'orientation' must be a unit quaternion [qx, qy, qz, qw] (its norm is 2)",
        "7:6: pose 'c': unknown pose key 'rpy' (did you mean 'rpy_deg'?)",
        "9:26: StorePose: unknown pose 'hom' (did you mean 'home'?)"]


CHOICES = """
    blackboard: {v: drink}
    root: {SubTree: {ref: LOOK, view: VIEW}}
    subtrees:
      LOOK:
        ports:
          view: {required: true, choices: [cubes, drinks, table]}
        root: {Log: {message: "{view}"}}
"""


def test_a_port_value_outside_its_choices_is_an_error_naming_file_subtree_port_and_hint(tmp_path):
    [problem] = problems(tmp_path, CHOICES.replace("VIEW", "drink"))
    assert problem == (f"{tmp_path / 'tree.yaml'}:5:35: SubTree 'LOOK': port 'view' must be one of 'cubes', "
                       "'drinks', 'table', got 'drink' (did you mean 'drinks'?)")
    # from a default, known before the run: refused when the file is read, naming where the value came from
    [problem] = problems(tmp_path, CHOICES.replace("VIEW", '"{v}"'))
    assert problem == (f"{tmp_path / 'tree.yaml'}:5:8: SubTree 'LOOK': port 'view' must be one of 'cubes', 'drinks', "
                       "'table', got 'drink' (did you mean 'drinks'?), read from {view} = /v (the tree's blackboard "
                       f"default at {tmp_path / 'tree.yaml'}:4:14)")
    # written by a node at run time: checked when the instance starts
    tree = build(tmp_path, CHOICES.replace("{v: drink}", "{v: cubes}").replace(
        "root: {SubTree: {ref: LOOK, view: VIEW}}",
        'root: {Sequence: {children: [{SetBlackboard: {key: v, value: drink}}, {SubTree: {ref: LOOK, view: "{v}"}}]}}'))
    assert tick(tree) == Status.FAILURE
    assert tree.root.children[1].feedback_message.endswith(
        "SubTree 'LOOK': port 'view' must be one of 'cubes', 'drinks', 'table', got 'drink' (did you mean 'drinks'?), "
        "read from {view} = /v (written by SetBlackboard 'SetBlackboard' at "
        f"{tmp_path / 'tree.yaml'}:5:31)")
    assert "default of port 'view'" in problems(tmp_path, CHOICES.replace("VIEW", "cubes").replace("{required: true,", "{default: tabel,"))[0]


def test_key_inside_strings_is_text_and_a_whole_key_keeps_its_type(tmp_path):
    tree = build(tmp_path, """
        blackboard: {bottle: bottle_a, n: 2, pos: [1, 2]}
        root:
          Sequence:
            children:
              - SetBlackboard: {key: action, value: "uncap:{bottle}"}
              - SetBlackboard: {key: whole, value: "{n}"}
              - SetBlackboard: {key: mixed, value: ["{n}", "x{n}", "{{n}}", "{{a}} {pos} }}"]}
    """)
    assert tick(tree) == Status.SUCCESS
    board = tree.blackboard
    assert board.get("/action") == "uncap:bottle_a" and board.get("/whole") == 2
    assert board.get("/mixed") == [2, "x2", "{n}", "{a} [1, 2] }"]
    [problem] = problems(tmp_path, 'root: {SetBlackboard: {key: "a{n}", value: 1}}\n')
    assert "'key' cannot hold blackboard references" in problem


def test_included_blackboards_are_initial_entries_the_including_file_overrides(tmp_path):
    (tmp_path / "a.yaml").write_text("version: 1\nblackboard: {recipe: [1, 2], speed: 1}\n")
    (tmp_path / "b.yaml").write_text("version: 1\nblackboard: {speed: 2}\n")
    doc = read_tree(tree_file(tmp_path, "include: [a.yaml]\nblackboard: {speed: 3}\nroot: Success\n"))
    assert doc.blackboard == {"recipe": [1, 2], "speed": 3}
    [problem] = problems(tmp_path, "include: [a.yaml, b.yaml]\nroot: Success\n")
    assert problem.startswith(f"{tmp_path / 'b.yaml'}:2:14: blackboard entry 'speed' is already set by")


def test_the_mixture_trees_share_one_recipe():
    alone, helped = read_tree(TREES / "prepare_mixture.yaml"), read_tree(TREES / "prepare_mixture_hrc.yaml")
    assert helped.blackboard["recipe"] == alone.blackboard["recipe"]
    for name in ("prepare_mixture.yaml", "prepare_mixture_hrc.yaml"):   # set in trees/mixture.yaml only
        assert "recipe" not in (yaml.safe_load((TREES / name).read_text()).get("blackboard") or {})


def test_a_switch_on_a_port_with_choices_covers_exactly_its_choices(tmp_path):
    found = problems(tmp_path, """
        root: {SubTree: {ref: S, v: a}}
        subtrees:
          S:
            ports:
              v: {required: true, choices: [a, b, c]}
            root:
              Switch:
                variable: "{v}"
                cases:
                  a: Success
                  bb: Success
    """)
    assert [p.split(":", 1)[1] for p in found] == [
        "12:9: Switch: no case for 'b', 'c' of port 'v''s choices, and no default",
        "14:11: Switch: case 'bb' is not one of port 'v''s choices (did you mean 'b'?)"]


def test_switch_and_try_catch_name_their_missing_parts(tmp_path):
    found = problems(tmp_path, """
        root:
          Sequence:
            children:
              - Switch: {variable: "{v}", cases: {}}
              - TryCatch: {try: [], catch: Success}
              - TryCatch: {try: [Success]}
    """)
    assert [p.split(":", 1)[1].split(":", 2)[2] for p in found] == [
        " 'cases' must be a mapping of case value: node (at least one)",
        " 'try' is empty: a composite needs at least one child",
        " TryCatch: missing required parameter 'catch'"]


def test_show_labels_switch_cases_and_try_catch_parts(tmp_path):
    from bt_runtime.observe.recorder import node_table
    from bt_runtime.observe.render import ascii_tree, dot

    switch = build(tmp_path, SWITCH + "        default: {Scripted: {name: d}}\n")
    lines = ascii_tree(node_table(switch.root)).splitlines()
    assert [line.split("── ")[1].split(" ")[0] for line in lines[1:]] == ["[a]", "[b]", "[default]"]
    assert 'n0 -> n3 [label="default"]' in dot(node_table(switch.root))
    catch = build(tmp_path, TRY)
    roles = [row.get("role") for row in node_table(catch.root)]
    assert roles.count("catch") == 1 and roles.count("try") == 2   # first, and the Retry (not its child)
