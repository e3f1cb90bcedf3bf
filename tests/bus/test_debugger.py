"""The debugger over real zenoh: `run --publish --debug` paused before a node from the first tick, stepped,
resumed, and its subtree file reloaded (a valid edit swapped into the next instance, an invalid one
refused with its FILE:LINE:COLUMN and the run going on), all through `bt-runtime debug ...`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from bus_fakes import free_port

from bt_runtime.observe.replay import read_log, state_text

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's bt_runtime in every process

MAIN = """version: 1
name: job
include: [marks.yaml]
blackboard: {note: none}
root:
  Sequence:
    name: job
    children:
      - SubTree: {ref: mark, name: first}
      - Wait: {name: middle, seconds: 0.5}
      - SubTree: {ref: mark, name: second}
"""
MARKS = """version: 1
subtrees:
  mark:
    root:
      Sequence:
        name: body
        children:
          - Wait: {name: short, seconds: 0.1}
          - SetBlackboard: {key: /note, value: old}
"""


def cli(port: int, *argv: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bt_runtime", "debug", *argv, "--no-multicast",
                           "--connect", f"tcp/127.0.0.1:{port}", "--timeout", "10"],
                          capture_output=True, text=True, timeout=timeout, env=ENV)


@pytest.fixture
def run(tmp_path):
    """A `run --publish --debug --break middle` of MAIN in its own process: (port, tmp_path, process)."""
    (tmp_path / "main.yaml").write_text(MAIN)
    (tmp_path / "marks.yaml").write_text(MARKS)
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", "main.yaml", "--robot", "none", "--publish",
                             "--debug", "--break", "middle", "--log", "run.jsonl", "--no-multicast",
                             "--listen", f"tcp/127.0.0.1:{port}"],
                            cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    yield port, tmp_path, proc
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=30)


def notes(log: Path) -> list[str]:
    """The values written to /note, in order, from the flight log."""
    records = [json.loads(line) for line in log.read_text().splitlines()]
    return [r["value"] for r in records if r.get("ev") == "bb" and r.get("key") == "/note"]


@pytest.mark.slow
def test_paused_before_a_node_stepped_reloaded_and_resumed_over_the_bus(run):
    port, folder, proc = run
    state = cli(port, "state")
    assert state.returncode == 0, state.stderr
    assert "job: paused before job/middle; breakpoints: middle" in state.stdout  # the first instance ran, middle did not start

    # an invalid edit: refused with where it is wrong, the old nodes kept, the tree still paused
    (folder / "marks.yaml").write_text(MARKS.replace("value: old", "valu: new"))
    refused = cli(port, "reload")
    assert refused.returncode == 2, refused.stdout + refused.stderr
    assert "reload refused: marks.yaml:9:13: SetBlackboard: missing required parameter 'value'" in refused.stderr
    assert "paused before job/middle" in cli(port, "state").stdout

    # a valid edit: swapped into the instance that has not started, the finished one keeps its old nodes
    (folder / "marks.yaml").write_text(MARKS.replace("value: old", "value: new"))
    reloaded = cli(port, "reload")
    assert reloaded.returncode == 0, reloaded.stderr
    assert "reload waiting: mark changed: swapped job/second; job/first keep the old nodes until started again" \
        in reloaded.stdout

    wrong = cli(port, "break", "sekond")
    assert wrong.returncode == 2 and "no node 'sekond' in tree job (did you mean 'second'?)" in wrong.stderr
    stepped = cli(port, "step")  # middle starts and ends; the next node to start is the second instance
    assert stepped.returncode == 0 and "job: paused before job/second" in stepped.stdout, stepped.stderr
    resumed = cli(port, "resume")
    assert resumed.returncode == 0 and "resumed from job/second" in resumed.stdout, resumed.stderr
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "job: SUCCESS (finished)" in err
    assert notes(folder / "run.jsonl") == ["old", "new"]  # written by the first instance, then by the reloaded second
    # the flight log has the swapped-in nodes (the second instance at once, the first once the run is past
    # it): replay shows the second instance's new parameter beside the first's old one
    log = read_log(folder / "run.jsonl")
    swaps = [ev["tick"] for ev in log.events if ev["ev"] == "nodes"]
    assert 'value="new"' not in state_text(log, swaps[0] - 1)
    shown = state_text(log, swaps[0])
    assert shown.count('value="old"') == 1 and shown.index('value="old"') < shown.index('value="new"')
