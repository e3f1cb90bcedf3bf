"""A flight log is input like any other: `replay` refuses a malformed one with its file and line, exit 2,
never a traceback (red-team G5), and reads only its own format version, in tick order (G6)."""

from __future__ import annotations

import json

import pytest

from bt_runtime.cli.main import main

START = {"ev": "start", "version": 1, "tick": 0, "t": 0.0, "tree": "t", "blackboard": {},
         "nodes": [{"id": 0, "parent": None, "path": "s", "type": "Sequence", "name": "s"},
                   {"id": 1, "parent": 0, "path": "s/w", "type": "Wait", "name": "w"}]}
STATUS = {"ev": "status", "tick": 1, "t": 0.02, "node": 1, "from": "INVALID", "to": "RUNNING"}
END = {"ev": "end", "tick": 3, "t": 0.06, "status": "SUCCESS"}


def replay(tmp_path, capsys, records) -> tuple[int, str]:
    """The exit status, and what was printed (stderr, then stdout)."""
    path = tmp_path / "run.jsonl"
    path.write_text("".join(r if isinstance(r, str) else json.dumps(r) + "\n" for r in records))
    code = main(["replay", str(path)])
    printed = capsys.readouterr()
    return code, printed.err + printed.out


@pytest.mark.parametrize("bad, problem", [
    ({**STATUS, "node": 99999}, "node 99999 is not one of the tree's 2 nodes"),
    ({**STATUS, "tick": "x"}, "a status record needs a tick (an integer) and a time t (a number)"),
    ({**STATUS, "t": "y"}, "a status record needs a tick (an integer) and a time t (a number)"),
    ({**STATUS, "to": "BOGUS"}, "a status change must be between INVALID, RUNNING, SUCCESS, FAILURE"),
    ({"ev": "feedback", "tick": 1, "t": 0.0, "node": 0, "message": 5}, "a feedback message must be a string"),
    ([1, 2], "not a flight-recorder record (a JSON list)"),
    (5, "not a flight-recorder record (a JSON int)"),
    (None, "not a flight-recorder record (a JSON null)"),
    ({**START, "tick": 0}, "a second start record"),
])
def test_a_malformed_record_is_named_with_its_line(tmp_path, capsys, bad, problem):
    code, err = replay(tmp_path, capsys, [START, "\n", bad, END])
    assert (code, err.strip()) == (2, f"error: {tmp_path / 'run.jsonl'}:3: {problem}")  # line 2 is blank


def test_a_start_record_without_a_node_table_is_refused(tmp_path, capsys):
    code, err = replay(tmp_path, capsys, [{**START, "nodes": "abc"}, END])
    assert code == 2 and "run.jsonl:1: the start record's nodes are not a node table" in err


def test_another_format_version_or_records_out_of_order_are_refused(tmp_path, capsys):
    code, err = replay(tmp_path, capsys, [{**START, "version": 99}, STATUS, END])
    assert code == 2 and "run.jsonl:1: flight-log format version 99; this runtime reads versions 1 and 2" in err
    code, err = replay(tmp_path, capsys, [START, END, STATUS])
    assert code == 2 and "run.jsonl:3: tick 1 after tick 3: the records are out of order" in err
    code, out = replay(tmp_path, capsys, [START, STATUS, END])
    assert code == 0 and "s/w: INVALID -> RUNNING" in out and "end: SUCCESS" in out
