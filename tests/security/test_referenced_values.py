"""A value a parameter reads through a `{key}` reference is checked against the parameter's declared type
and range, as a literal is, wherever it comes from (red-team C1-C4): `--set`, a `blackboard:` default,
a subtree port, a ForEach's items. Known before the run, it is refused before the first tick, exit 2,
naming the parameter, the reference and where the value came from (tests/core/test_core_values_at_run_time.py:
a value written at run time fails the node reading it, with that message)."""

from __future__ import annotations

import pytest

from bt_runtime.cli.main import main
from bt_runtime.core.blackboard import Overrides
from bt_runtime.core.registry import REGISTRY
from bt_runtime.tree.loader import check_entries
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import EXIT_INVALID, TreeError

TMO = 'version: 1\nname: tmo\nblackboard: {t: 1.0}\nroot:\n  Timeout: {seconds: "{t}", child: {Wait: {seconds: 30}}}\n'
WAIT = 'version: 1\nname: w\nblackboard: {secs: 1.0}\nroot: {Wait: {seconds: "{secs}"}}\n'


def write(tmp_path, text: str, name: str = "t.yaml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def refused(capsys, *argv: str) -> str:
    """Run the CLI, which must refuse the input with exit 2 and one message, no traceback; its stderr."""
    capsys.readouterr()
    assert main(list(argv)) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "Traceback" not in err and "raised" not in err, err
    return err


@pytest.mark.parametrize("value, problem", [
    (".nan", "must be a finite number, got nan"), ("-.inf", "must be a finite number, got -inf"),
    ("nan", "must be a number, not a string ('nan')"), ("inf", "must be a number, not a string ('inf')"),
    ("-1", "must be at least 0, got -1"), ("1.0e+9", "must be at most 86400, got 1e+09")])
def test_c1_c2_a_timeout_read_from_set_is_refused_before_the_first_tick(tmp_path, capsys, value, problem):
    """C1, C2: `--set t=.nan`, `nan`, `inf` ran until --time-limit (the Timeout never fired); `t=-1` failed at once."""
    tree = write(tmp_path, TMO)
    err = refused(capsys, "run", tree, "--robot", "none", "--time-limit", "4", "--set", f"t={value}")
    assert err == f"{tree}:5:3: Timeout: 'seconds' {problem}, read from {{t}} (set by --set t)\n"


@pytest.mark.parametrize("value, problem", [
    ("nan", "must be a number, not a string ('nan')"), ("1e400", "must be a number, not a string ('1e400')"),
    ("1.0e+400", "must be a finite number, got inf"), ("1.0e+9", "must be at most 86400, got 1e+09"),
    ("-5", "must be at least 0, got -5"), ("abc", "must be a number, not a string ('abc')"),
    ("[1, 2]", "must be a number, not a list"), ("{a: 1}", "must be a number, not a mapping")])
def test_c1_c2_c3_a_wait_read_from_set_is_refused_naming_set_and_the_key(tmp_path, capsys, value, problem):
    """C1-C3: Wait never ended (nan, 1e400, 1e9), ended at once (-5), or raised ValueError at the first tick
    naming neither --set nor the key (abc, [1,2], {a: 1})."""
    tree = write(tmp_path, WAIT)
    err = refused(capsys, "run", tree, "--robot", "none", "--time-limit", "4", "--set", f"secs={value}")
    assert err == f"{tree}:4:8: Wait: 'seconds' {problem}, read from {{secs}} (set by --set secs)\n"


def test_c4_a_set_key_the_tree_does_not_have_is_refused_for_run_and_eval(tmp_path, capsys):
    tree = write(tmp_path, TMO)
    err = refused(capsys, "run", tree, "--robot", "none", "--set", "tt=3")
    assert err == f"--set tt: {tree} has no blackboard entry 'tt' (did you mean 't'?)\n"
    err = refused(capsys, "eval", tree, "--trials", "1", "--workers", "1", "--set", "tt=3")
    assert err.splitlines()[-1] == f"--set tt: {tree} has no blackboard entry 'tt' (did you mean 't'?)"
    err = refused(capsys, "eval", tree, "--trials", "1", "--workers", "1", "--sweep", "tt=1,2")
    assert err.splitlines()[-1] == f"--sweep tt: {tree} has no blackboard entry 'tt' (did you mean 't'?)"
    err = refused(capsys, "eval", tree, "--trials", "1", "--workers", "1", "--sweep", "t=1,-1")
    assert "Timeout: 'seconds' must be at least 0, got -1, read from {t} (set by --sweep t)" in err


def test_the_tree_s_keys_are_those_it_declares_reads_or_writes_at_the_root(tmp_path):
    tree = read_tree(write(tmp_path, """version: 1
name: keys
blackboard: {declared: 1}
expect: {done: [{held: {object: "{judged}"}}]}
root:
  Sequence:
    children:
      - Log: {message: "read {inside} a string"}
      - SetBlackboard: {key: written, value: "{/rooted}"}
      - CheckBlackboard: {key: checked, exists: true}
      - ForEach: {items: [1], as: item, child: Success}
      - SubTree: {ref: S, port: "{passed}"}
subtrees:
  S:
    ports: {port: {}, local: {default: 1}}
    root: {Log: {message: "{local} {port}"}}
"""))
    root_keys = ["declared", "judged", "inside", "written", "rooted", "checked", "item", "passed"]
    check_entries(tree, Overrides(dict.fromkeys(root_keys, 1)))
    for local in ("local", "port"):  # a subtree instance's own keys: --set would set a root entry nobody reads
        with pytest.raises(TreeError, match=f"has no blackboard entry '{local}'"):
            check_entries(tree, {local: 1})
    check_entries(tree, Overrides({"local": 1}, optional=["local"]))  # a preset's key the tree lacks: ignored


def test_a_default_that_its_parameter_refuses_is_an_error_of_the_file(tmp_path, capsys):
    """The file's own `blackboard:` entries, checked by validate as the parameters reading them would."""
    tree = write(tmp_path, TMO.replace("{t: 1.0}", "{t: -1, o: [0, .inf], 2: x}"))
    err = refused(capsys, "validate", tree)
    assert err.splitlines() == [
        f"{tree}:3:35: blackboard entry 2 must be a name (a letter or _, then letters, digits, _ and -), as "
        '"{key}" reads it', "1 of 1 file(s) invalid"]
    err = refused(capsys, "validate", write(tmp_path, TMO.replace("{t: 1.0}", "{t: -1, o: [0, .inf]}")))
    assert err.splitlines() == [
        f"{tree}:5:3: Timeout: 'seconds' must be at least 0, got -1, read from {{t}} (the tree's blackboard "
        f"default at {tree}:3:14)",
        f"{tree}:3:21: blackboard entry 'o' holds inf at [1]: numbers must be finite", "1 of 1 file(s) invalid"]


SUBTREES = """version: 1
name: sub
blackboard: {cfg: {secs: 0.1}, list: [0.1, 0.2], mode: fast}
root:
  Sequence:
    children:
      - SubTree: {ref: W, secs: "{cfg.secs}"}
      - SubTree: {ref: W, secs: 0.1}
      - SubTree: {ref: W}
      - ForEach: {items: "{list}", as: s, child: {Wait: {seconds: "{s}"}}}
      - Switch: {variable: "{mode}", cases: {fast: Success, slow: {Wait: {seconds: "{cfg}"}}}}
subtrees:
  W:
    ports: {secs: {default: 0.1}}
    root: {Wait: {seconds: "{secs}"}}
"""


def test_values_known_before_the_run_are_followed_through_ports_items_and_switches(tmp_path, capsys):
    tree = write(tmp_path, SUBTREES)
    assert main(["validate", tree]) == 0  # the Switch's slow case, which would refuse {cfg}, is not taken
    err = refused(capsys, "run", tree, "--robot", "none", "--set", "cfg={secs: .inf}", "--set", "list=[1, -3]")
    assert err.splitlines() == [
        f"{tree}:15:12: Wait: 'seconds' must be a finite number, got inf, read from {{secs}} (passed to port 'secs' "
        f"of SubTree 'W' at {tree}:7:9, from {{cfg.secs}} (set by --set cfg))",
        f"{tree}:10:51: Wait: 'seconds' must be at least 0, got -3, read from {{s}} (written by ForEach 'ForEach' at "
        f"{tree}:10:9, item 2 of {{list}} (set by --set list))"]
    err = refused(capsys, "run", tree, "--robot", "none", "--set", "mode=slow")
    assert err == (f"{tree}:11:68: Wait: 'seconds' must be a number, not a mapping, read from {{cfg}} (the tree's "
                   f"blackboard default at {tree}:3:14)\n")
    err = refused(capsys, "validate", write(tmp_path, SUBTREES.replace("{default: 0.1}", "{default: abc}")))
    assert (f"Wait: 'seconds' must be a number, not a string ('abc'), read from {{secs}} (the default of port 'secs' "
            f"of subtree 'W' at {tree}:14:29)") in err


REGISTRY.load_entry_points()
RANGED = sorted((spec.type, p.name) for spec in REGISTRY.specs() for p in spec.params.values()
                if p.direction == "in" and p.ref and p.type in ("number", "integer")
                and (p.minimum, p.exclusive_minimum, p.maximum) != (None, None, None))


def _filler(param):
    """A value that fits a required parameter other than the one tried."""
    if param.direction == "out":
        return '"{o}"'
    if param.choices:
        return param.choices[0]
    return {"node": "Success", "nodes": "[Success]", "pose": "[0.3, 0, 0.2, 0, 0, 0, 1]", "array": "[]",
            "boolean": "false", "string": "x"}.get(param.type, param.minimum if param.minimum is not None else 1)


def _outside(param) -> list:
    out = []
    if param.minimum is not None:
        out.append(param.minimum - 1)
    if param.exclusive_minimum is not None:
        out.append(param.exclusive_minimum)
    if param.maximum is not None:
        out.append(param.maximum + 1)
    return out


def test_every_range_of_the_shipped_node_types_is_declared():
    assert {("Wait", "seconds"), ("Timeout", "seconds"), ("AskHuman", "timeout"), ("MoveTo", "speed"),
            ("MoveTo", "acc"), ("GripperOpen", "position"), ("GripperClose", "position"), ("Skill", "duration_scale"),
            ("Skill", "cycles"), ("Skill", "max_tilt"), ("Skill", "hold"), ("LiquidLevel", "tolerance"),
            ("ObjectAt", "upright"), ("ObjectAt", "tolerance"), ("LocateObject", "settle"),
            ("LocateObject", "approach"), ("FreeSpot", "level"), ("ObjectIn", "target_age")} <= set(RANGED)
    bounded_above = {(s.type, p.name) for s in REGISTRY.specs() for p in s.params.values() if p.maximum is not None}
    assert {("Wait", "seconds"), ("Timeout", "seconds"), ("GripperClose", "position"), ("Skill", "hold"),
            ("Skill", "duration_scale"), ("Skill", "cycles"), ("LiquidLevel", "tolerance")} <= bounded_above


@pytest.mark.parametrize("node, name", RANGED)
def test_a_value_outside_a_declared_range_is_refused_as_a_literal_and_through_a_reference(tmp_path, node, name):
    spec = REGISTRY.get(node)
    param = spec.params[name]
    others = "".join(f"    {p.name}: {_filler(p)}\n" for p in spec.params.values() if p.required and p.name != name)
    for bad in _outside(param):
        literal = write(tmp_path, f"version: 1\nname: r\nroot:\n  {node}:\n    {name}: {bad}\n{others}")
        with pytest.raises(TreeError, match=rf"t.yaml:5:\d+: {node}: '{name}' must be"):
            read_tree(literal)
        referenced = read_tree(write(tmp_path, f'version: 1\nname: r\nroot:\n  {node}:\n    {name}: "{{v}}"\n{others}'))
        with pytest.raises(TreeError) as error:
            check_entries(referenced, Overrides({"v": bad}, {"v": "--set v"}))
        assert f"{node}: '{name}' must be" in str(error.value) and str(error.value).endswith(
            f", got {bad:g}, read from {{v}} (set by --set v)")


def test_non_finite_numbers_inside_lists_are_refused_written_or_referenced(tmp_path, capsys):
    move = 'version: 1\nname: m\nblackboard: {lift: 0.1}\nroot: {MoveTo: {pose: [0.3, 0, 0.2, 0, 0, 0, 1], offset: OFF}}\n'
    err = refused(capsys, "validate", write(tmp_path, move.replace("OFF", "[0, 0, .nan]")))
    assert "4:58: MoveTo: 'offset' must hold finite numbers only, got nan at [2]" in err
    tree = write(tmp_path, move.replace("OFF", '[0, 0, "{lift}"]'))
    err = refused(capsys, "run", tree, "--robot", "none", "--set", "lift=.inf")
    assert err == (f"{tree}:4:8: MoveTo: 'offset' must hold finite numbers only, got inf at [2], read from {{lift}} "
                   "(set by --set lift)\n")


def test_the_check_before_the_run_is_bounded_however_long_the_lists(tmp_path):
    """A ForEach's child is followed item by item up to loader.WALK_BUDGET nodes: nested ForEach over two
    --set lists of 100 000 items is checked in well under a second, what lies past the budget when read."""
    import time

    tree = read_tree(write(tmp_path, """version: 1
name: big
blackboard: {outer: [1], inner: [0.1]}
root:
  ForEach:
    items: "{outer}"
    as: o
    child: {ForEach: {items: "{inner}", as: i, child: {Wait: {seconds: "{i}"}}}}
"""))
    started = time.perf_counter()
    check_entries(tree, Overrides({"outer": list(range(100_000)), "inner": [0.1] * 100_000 + [-1]}))
    assert time.perf_counter() - started < 2.0
    with pytest.raises(TreeError, match=r"got -1, read from \{i\} \(written by ForEach .* item 11 of \{inner\}"):
        check_entries(tree, Overrides({"outer": [1, 2], "inner": [0.1] * 10 + [-1]}))


@pytest.mark.parametrize("value", ["[" * 100_000, "1" + "0" * 5000])
def test_a_set_value_too_deep_or_too_long_for_python_is_one_message(tmp_path, capsys, value):
    """yaml.safe_load raised RecursionError or ValueError (an integer of over 4300 digits): a traceback."""
    err = refused(capsys, "run", write(tmp_path, WAIT), "--robot", "none", "--set", f"secs={value}")
    assert err.startswith("error: --set 'secs=") and err.endswith("...: the value is too large or too deeply nested\n")
