"""`bt-runtime subtrees`: the subtrees a user can build a task from, with where they are and their ports."""

from pathlib import Path

from bt_runtime.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def test_subtrees_lists_its_own_and_its_includes_once_with_their_ports(tmp_path, capsys):
    (tmp_path / "lib.yaml").write_text(
        "version: 1\nname: lib\nsubtrees:\n  PAUSE:\n    description: Waits a while.\n"
        "    ports:\n      seconds: {default: 0.5}\n      why: {required: true}\n"
        "    root: {Wait: {seconds: \"{seconds}\"}}\nroot: Success\n")
    (tmp_path / "task.yaml").write_text(
        "version: 1\nname: task\ninclude: [lib.yaml]\nroot: {SubTree: {ref: PAUSE, why: x}}\n")
    assert main(["subtrees", str(tmp_path / "task.yaml"), str(tmp_path / "lib.yaml")]) == 0
    out = capsys.readouterr().out
    assert out.count("PAUSE  (") == 1 and f"{tmp_path / 'lib.yaml'}:4:3" in out
    assert "    Waits a while.\n    - seconds (default 0.5)\n    - why (required)" in out
    assert main(["subtrees", "--format", "markdown", str(tmp_path / "task.yaml")]) == 0
    assert "| `PAUSE` |" in capsys.readouterr().out


def test_the_shared_trees_offer_their_subtrees():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "bt_runtime", "subtrees", *map(str, sorted((ROOT / "trees").glob("*.yaml")))],
                         capture_output=True, text=True, timeout=60, cwd=ROOT).stdout
    for name in ("PICK_PLACE_CHECKED", "TAKE_SIDE", "POUR_WITH_HELP", "SHAKE_AND_SERVE", "BRING_TO_HUMAN"):
        assert f"\n{name}  ({ROOT / 'trees'}/" in out
