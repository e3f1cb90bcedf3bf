"""`Timeout` and `--time-limit` end any node, also one blocked inside its tick (red-team A23: a MoveTo
blocking in planning froze the runner past its own Timeout and the time limit)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import core_test_nodes
import pytest
from helpers import build, events, run
from py_trees.common import Status

from bt_runtime.core.clock import WallClock
from bt_runtime.core.context import Context
from bt_runtime.core.deadline import Deadlines, TickAlarm, TickInterrupted

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


@pytest.mark.parametrize("clock", [WallClock, None], ids=["wall clock", "stepped clock"])
@pytest.mark.parametrize("block", ["", "{seconds: 30}"], ids=["wait for ever", "sleep"])
def test_a_timeout_fails_a_node_blocked_in_its_tick_and_the_tree_goes_on(tmp_path, clock, block):
    tree = build(tmp_path, f"""
        root:
          Fallback:
            children:
              - Timeout:
                  seconds: 0.3
                  child:
                    Sequence:
                      children:
                        - Scripted: {{name: before}}
                        - Parallel: {{children: [Scripted: {{name: beside, script: [RUNNING]}}, Block: {block}]}}
              - Scripted: {{name: recovery}}
        """, context=Context(clock=clock()) if clock else None)
    started = time.monotonic()
    result = run(tree, time_limit=20)
    took = time.monotonic() - started
    assert result.status == Status.SUCCESS and result.reason == "finished"
    limit = 0.3 if clock else 1.0  # a stepped clock's tick gets at least STEPPED_MIN_S of wall time
    assert limit <= took < limit + 0.5, took
    timeout = next(n for n in tree.root.iterate() if n.name == "Timeout")
    assert "a tick blocked past the deadline" in timeout.feedback_message
    assert ("terminate", "beside", "INVALID") in events()  # the halt reached the blocked node's siblings
    assert ("init", "recovery") in events()
    assert tree.context.deadlines.earliest() is None


def test_a_timer_that_went_off_before_a_deadline_changed_interrupts_nothing():
    """Python runs a signal handler bytecodes after the signal: a Timeout's timer that went off while
    the Timeout cleared its deadline must not end the tick in the name of the next deadline (the run's
    time limit; CI once failed a run 19.7 s early that way)."""
    deadlines, clock = Deadlines(), WallClock()
    run_owner, timeout_owner = object(), object()
    alarm = TickAlarm(clock, deadlines)
    alarm.install()
    try:
        deadlines.set(run_owner, clock.now() + 20)
        with alarm:
            deadlines.set(timeout_owner, clock.now() + 0.5)
            deadlines.clear(timeout_owner)        # re-armed on the time limit, 20 s away...
            alarm._fire(signal.SIGALRM, None)     # ...when the handler of the Timeout's signal runs late
            time.sleep(0.01)
        with pytest.raises(TickInterrupted) as caught, alarm:  # a timer still due fires as before
            deadlines.set(timeout_owner, clock.now() + 0.001)
            time.sleep(1)
        assert caught.value.owner is timeout_owner
    finally:
        alarm.uninstall()


def test_the_time_limit_ends_a_run_blocked_in_its_first_tick_and_halts_it(tmp_path):
    marker = tmp_path / "halted"
    tree = build(tmp_path, f"""
        root:
          Parallel: {{children: [TouchOnHalt: {{path: "{marker}"}}, Block: {{}}]}}
        """, context=Context(clock=WallClock()))
    started = time.monotonic()
    result = run(tree, time_limit=0.5)
    assert 0.45 <= time.monotonic() - started < 1.0  # the clock started when the tree was built
    assert result.status == Status.FAILURE and result.reason == "time limit" and result.ticks == 1
    assert marker.read_text() == "halted\n"  # caught in its first tick, it was still halted


def test_a_timeout_that_is_not_blocked_behaves_as_before(tmp_path):
    tree = build(tmp_path, """
        root:
          Timeout: {seconds: 0.1, child: {Scripted: {name: slow, script: [RUNNING]}}}
        """)
    result = run(tree)
    assert result.status == Status.FAILURE and result.ticks == 6  # 0.1 s at 50 Hz on a stepped clock
    assert tree.root.feedback_message == "timed out after 0.1 s"


@pytest.mark.parametrize("args, reason, code", [(["--time-limit", "1"], "time limit", 1), ([], "interrupted", 130)])
def test_bt_runtime_run_ends_a_blocked_tree_by_the_time_limit_or_a_signal(tmp_path, args, reason, code):
    path = tmp_path / "tree.yaml"
    log = tmp_path / "run.jsonl"
    path.write_text("version: 1\nplugins: [core_test_nodes]\nroot:\n  Block: {}\n")
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", str(path), "--robot", "none", "--log",
                             str(log), *args], cwd=ROOT, env={"PYTHONPATH": f"{HERE}:{ROOT}", "PATH": ""},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not (log.exists() and log.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)  # the run has started
    started = time.monotonic()
    if not args:
        time.sleep(0.3)
        proc.terminate()
    while '"ev":"end"' not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.01)
    ended = time.monotonic()   # the tree ended: what follows is the interpreter's exit (seconds on a loaded machine)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert f"FAILURE ({reason})" in err
    assert ended - started < 2.0
    assert '"ev":"end"' in log.read_text().splitlines()[-1]
    assert core_test_nodes  # the plugin the tree names
