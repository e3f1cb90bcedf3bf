"""The bt-runtime command line: exit codes, output formats, interrupts, the flight log after a crash."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import tree_file

from bt_runtime.cli.main import main
from bt_runtime.observe.replay import read_log, state_at

SUCCESS_TREE = "root: {Sequence: {children: [{SetBlackboard: {key: n, value: '{n}'}}, {Wait: {seconds: 0.1}}]}}\n"


def cli(*args: str, timeout: float = 60, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.path.dirname(__file__)}
    return subprocess.run([sys.executable, "-m", "bt_runtime", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, **kwargs)


def test_validate_exit_codes(tmp_path, capsys):
    good = tree_file(tmp_path, "root: Success\n", "good.yaml")
    bad = tree_file(tmp_path, "root: {Wait: {}}\n", "bad.yaml")
    assert main(["validate", "--allow-plugins", str(good)]) == 0
    assert main(["validate", "--allow-plugins", str(good), str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:3:8: Wait: missing required parameter 'seconds'" in err
    assert "Traceback" not in err


def test_run_exit_codes_follow_the_root_status(tmp_path):
    ok = tree_file(tmp_path, SUCCESS_TREE, "ok.yaml")
    assert main(["run", str(ok), "--robot", "none", "--set", "n=3"]) == 0
    fail = tree_file(tmp_path, "root: Failure\n", "fail.yaml")
    assert main(["run", str(fail), "--robot", "none"]) == 1
    assert main(["run", str(tmp_path / "missing.yaml"), "--robot", "none"]) == 2
    assert main(["run", str(ok), "--robot", "nosuchrobot"]) == 2
    assert main(["run", str(ok), "--robot", "none", "--set", "novalue"]) == 2


def test_set_from_a_preset_file(tmp_path, capsys):
    from bt_runtime.cli.argtypes import parse_sets

    preset = tmp_path / "preset.yaml"
    preset.write_text("# a preset\nmethod: bc\nn: 3\n")
    assert parse_sets([f"@{preset}", "n=4"]) == {"method": "bc", "n": 4}  # later items override
    assert parse_sets(["n=4", f"@{preset}"]) == {"method": "bc", "n": 3}
    ok = tree_file(tmp_path, SUCCESS_TREE, "ok.yaml")
    assert main(["run", str(ok), "--robot", "none", "--set", f"@{preset}"]) == 0
    (tmp_path / "list.yaml").write_text("[1, 2]\n")
    for bad, message in ((tmp_path / "list.yaml", "expected a mapping"), (tmp_path / "none.yaml", "cannot read")):
        capsys.readouterr()
        assert main(["run", str(ok), "--robot", "none", "--set", f"@{bad}"]) == 2
        assert message in capsys.readouterr().err


def test_a_failed_run_says_where_and_why(tmp_path, capsys):
    tree = tree_file(tmp_path, """
        root:
          Sequence:
            children:
              - Log: {message: first}
              - Timeout: {name: waited too long, seconds: 0.1, child: {Wait: {seconds: 5}}}
        """)
    assert main(["run", str(tree), "--robot", "none"]) == 1
    assert "  failed at waited too long: timed out after 0.1 s" in capsys.readouterr().err
    assert main(["run", str(tree), "--robot", "none", "--time-limit", "0.05"]) == 1
    assert "failed at" not in capsys.readouterr().err   # halted by the time limit: no failed path to name


def test_time_limit_fails_and_halts(tmp_path):
    flag = tmp_path / "halted"
    tree = tree_file(tmp_path, f"root: {{TouchOnHalt: {{path: '{flag}'}}}}\n")
    assert main(["run", str(tree), "--robot", "none", "--time-limit", "1.0"]) == 1
    assert flag.read_text() == "halted\n"


def test_show_formats(tmp_path, capsys):
    tree = tree_file(tmp_path, "root: {Sequence: {name: top, children: [Success, {Wait: {seconds: 1}}]}}\n")
    assert main(["show", str(tree)]) == 0
    text = capsys.readouterr().out
    assert 'Sequence "top"' in text and "└── Wait seconds=1" in text
    assert main(["show", str(tree), "--format", "dot"]) == 0
    assert "n0 -> n2;" in capsys.readouterr().out
    assert main(["show", str(tree), "--format", "json"]) == 0
    nodes = json.loads(capsys.readouterr().out)["nodes"]
    assert [n["type"] for n in nodes] == ["Sequence", "Success", "Wait"]


def test_nodes_and_schema_come_from_the_registry(tmp_path, capsys):
    assert main(["nodes", "Retry"]) == 0
    out = capsys.readouterr().out
    assert "attempts: integer >= 1, required" in out
    assert main(["nodes", "Retyr"]) == 2
    assert "did you mean 'Retry'" in capsys.readouterr().err
    schema_path = tmp_path / "schema.json"
    assert main(["schema", "--out", str(schema_path)]) == 0
    schema = json.loads(schema_path.read_text())
    retry = schema["definitions"]["node_Retry"]["properties"]["Retry"]
    assert retry["required"] == ["child", "attempts"] and retry["additionalProperties"] is False
    assert "node_Selector" in schema["definitions"]


@pytest.mark.slow
def test_sigint_halts_the_tree_and_exits_130(tmp_path):
    flag = tmp_path / "halted"
    log = tmp_path / "run.jsonl"
    tree = tree_file(tmp_path, f"root: {{TouchOnHalt: {{path: '{flag}'}}}}\n")
    env = {**os.environ, "PYTHONPATH": os.path.dirname(__file__)}
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", str(tree), "--robot", "none",
                             "--log", str(log)], env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 30
    while not (log.exists() and log.stat().st_size) and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130
    assert flag.read_text() == "halted\n"
    end = json.loads(log.read_text().splitlines()[-1])
    assert end["ev"] == "end" and end["status"] == "FAILURE"


@pytest.mark.slow
def test_flight_log_after_a_crash_mid_tick_keeps_every_finished_tick(tmp_path):
    log = tmp_path / "crash.jsonl"
    tree = tree_file(tmp_path, "root: {Sequence: {children: [{Log: {message: hi}}, {CrashAt: {tick: 5}}]}}\n")
    result = cli("run", str(tree), "--robot", "none", "--log", str(log))
    assert result.returncode == 3  # the process died without clean-up
    run = read_log(log)
    assert any("no end record" in w for w in run.warnings)
    ticks = {e["tick"] for e in run.events}
    assert max(ticks) == 4  # tick 5, in progress when the process died, is lost; ticks 1-4 are all there
    _, _, board = state_at(run, 4)
    assert board["/count"] == 4
    status, feedback, _ = state_at(run, 1)
    assert status[0] == "RUNNING" and status[1] == "SUCCESS" and feedback[1] == "hi"


@pytest.mark.slow
def test_replay_prints_timeline_and_state(tmp_path):
    log = tmp_path / "run.jsonl"
    tree = tree_file(tmp_path, SUCCESS_TREE)
    assert cli("run", str(tree), "--robot", "none", "--set", "n=[1, 2]", "--log", str(log)).returncode == 0
    out = cli("replay", str(log)).stdout
    assert "blackboard /n = [1, 2]" in out and "Sequence/Wait: RUNNING -> SUCCESS" in out
    assert out.strip().splitlines()[-1].endswith("end: SUCCESS")
    state = cli("replay", str(log), "--tick", "2").stdout
    assert "● Wait seconds=0.1" in state and '/n = [1, 2]' in state
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{not json\n{}\n")
    result = cli("replay", str(bad))
    assert result.returncode == 2 and "not a flight-recorder record" in result.stderr
