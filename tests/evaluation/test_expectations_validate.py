"""`bt-runtime validate` checks a tree's success predicates (names, arguments, values) as it checks its
nodes, with a suggestion for a misspelt one, through the plugins' registered checks, and without MuJoCo."""

import subprocess
import sys
import textwrap

from bt_runtime.cli.main import main

TREE = textwrap.dedent("""\
    version: 2
    name: bad
    blackboard: {object: red_cube}
    expect:
      place:
        - on_top_off: {object: "{object}", support: tray}
        - held: {object: red_cub}
        - inside: {object: "{object}", in: basket}
      stack:
        - on_top_of: {object: "{object}", support: blue_cube}
    root: Success
    """)


def test_validate_names_every_bad_predicate_with_its_line_and_a_suggestion(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(TREE)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:6:7: expect.place: unknown predicate 'on_top_off' (did you mean 'on_top_of'?)" in err
    assert f"{path}:7:7: expect.place: held: 'object' must be one of" in err and "(did you mean 'red_cube'?)" in err
    assert f"{path}:8:7: expect.place: inside: unknown argument 'in'" in err
    assert ":10:" not in err   # the good one


def test_validate_checks_predicates_without_importing_mujoco(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(TREE)
    probe = ("import sys; from bt_runtime.cli.main import main; rc = main(['validate', sys.argv[1]]); "
             "print(rc, 'mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["2", "False"], out.stdout + out.stderr
    assert "unknown predicate 'on_top_off'" in out.stderr
