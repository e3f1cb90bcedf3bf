"""`bt-runtime eval` reads trees as every command does: includes from `--include-dir`, refused without it; a bad predicate or scene is refused before any trial."""

from bt_runtime.cli.main import main


def test_eval_takes_include_dirs_like_run(tmp_path, capsys):
    shared, mine = tmp_path / "shared", tmp_path / "mine"
    shared.mkdir()
    mine.mkdir()
    (shared / "lib.yaml").write_text("version: 1\nname: lib\nsubtrees:\n  PAUSE:\n    root: {Wait: {seconds: 0.1}}\n")
    tree = mine / "task.yaml"
    tree.write_text(f"version: 1\nname: task\ninclude: [{shared / 'lib.yaml'}]\nroot: {{SubTree: {{ref: PAUSE}}}}\n")
    assert main(["eval", str(tree), "--trials", "1", "--workers", "1"]) == 2
    assert "--include-dir" in capsys.readouterr().err
    assert main(["eval", str(tree), "--trials", "1", "--workers", "1", "--include-dir", str(shared)]) == 0
    assert "task: TSR 1.00 over 1 trials" in capsys.readouterr().out


def test_a_bad_predicate_is_refused_before_the_first_trial(tmp_path, capsys, monkeypatch):
    from drivers.evaluation import trials

    ran = []
    monkeypatch.setattr(trials, "run_trial", lambda *a, **k: ran.append(a))
    tree = tmp_path / "task.yaml"
    tree.write_text("version: 1\nname: task\nblackboard: {cube: red_cube}\nexpect:\n  place:\n"
                    "    - placed: {object: \"{cube}\", target: glass}\nroot: {Wait: {seconds: 0.1}}\n")
    assert main(["eval", str(tree), "--trials", "3", "--workers", "1"]) == 2
    assert f"{tree}:6:7: expect.place: placed: 'target' must be one of tray, basket" in capsys.readouterr().err
    assert main(["eval", str(tree), "--trials", "3", "--workers", "1", "--set", "cube=red_cub"]) == 2
    assert "'object' must be one of" in capsys.readouterr().err
    assert not ran


def test_an_unknown_scene_is_refused_before_the_first_trial(tmp_path, capsys, monkeypatch):
    from drivers.evaluation import trials

    ran = []
    monkeypatch.setattr(trials, "run_trial", lambda *a, **k: ran.append(a))
    tree = tmp_path / "task.yaml"
    tree.write_text("version: 1\nname: task\nroot: {Wait: {seconds: 0.1}}\n")
    assert main(["eval", str(tree), "--trials", "2", "--workers", "1", "--scene", "scene_insrt"]) == 2
    assert "--scene: scene 'scene_insrt': no file " in capsys.readouterr().err
    assert not ran
