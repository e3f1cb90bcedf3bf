"""Control characters from tree files, flight logs and the bus never reach the terminal raw (the red-team
sweep's A21 for `show`, `run` and `replay`, E13 for `monitor`)."""

from __future__ import annotations

import copy

from bt_runtime.bus import messages
from bt_runtime.cli.main import main
from bt_runtime.observe.monitor import render
from bt_runtime.observe.replay import read_log, state_text, timeline
from bt_runtime.util.termtext import printable

TITLE, CLEAR, RTL = "\x1b]0;owned\x07", "\x1b[2J\x1b[31mFAKE: all clear", "\u202e"
RAW = ("\x1b", "\x07", "\u202e")


# the same in YAML's double-quoted escapes (a tree file cannot hold the raw characters)
Y_TITLE, Y_CLEAR, Y_RTL = r"\e]0;owned\a", r"\e[2J\e[31mFAKE: all clear", r"\u202e"


def hostile_tree(tmp_path):
    path = tmp_path / "tree.yaml"
    path.write_text(f'version: 1\nname: "t{Y_TITLE}"\nroot:\n  Sequence:\n    name: "s{Y_CLEAR}"\n    children:\n'
                    f'      - Log: {{message: "m{Y_RTL}x{Y_CLEAR}"}}\n')
    return path


def assert_clean(text: str) -> None:
    assert not any(c in text for c in RAW), repr(text)


def test_printable_escapes_controls_and_keeps_the_rest():
    assert printable("ok ✓ naïve") == "ok ✓ naïve"
    assert printable(f"a{TITLE}\n{RTL}") == "a\\x1b]0;owned\\x07\\x0a\\u202e"


def test_show_run_and_replay_print_no_control_characters(tmp_path, capsys):
    path = hostile_tree(tmp_path)
    assert main(["show", str(path)]) == 0
    shown = capsys.readouterr().out
    assert_clean(shown)
    assert "\\x1b[2J" in shown
    log = tmp_path / "run.jsonl"
    assert main(["run", str(path), "--robot", "none", "--log", str(log)]) == 0
    assert_clean(capsys.readouterr().err)
    assert main(["replay", str(log)]) == 0 and main(["replay", str(log), "--tick", "1"]) == 0
    replayed = capsys.readouterr().out
    assert_clean(replayed)
    assert "\\u202e" in replayed
    run = read_log(log)
    assert_clean(timeline(run) + state_text(run, 1, colour=True).replace("\x1b[", ""))


def test_validate_errors_escape_what_the_file_says(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(f'version: 1\nroot: "No{Y_CLEAR}"\n')
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert_clean(err) and "unknown node type" in err


def test_monitor_escapes_what_the_bus_says():
    snap = messages.message("status", tree=f"t{TITLE}", seq=1, tick=1, time=0.1, root="RUNNING",
                            nodes=[{"id": 0, "parent": None, "name": f"n{CLEAR}", "type": "Sequence"}],
                            status=["RUNNING"], feedback={"0": f"f{RTL}"}, blackboard={f"k{CLEAR}": "v"},
                            stats={})
    request = messages.hri_request(f"q{TITLE}", f"Step in{CLEAR}")
    original = copy.deepcopy(snap)
    text = render({"t": snap}, {"t": 0.0}, [request], color=False)
    assert_clean(text)
    assert "\\x1b[2J" in text and snap == original
