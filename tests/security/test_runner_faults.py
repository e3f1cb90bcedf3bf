"""The runner's own faults end in one message and an exit status of their own (red-team F4, F5): a flight
log that can no longer be written (a full disk) names the file, and a node that raises names the node."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

from bt_runtime.util.errors import EXIT_CRASHED, EXIT_INVALID

ROOT = Path(__file__).resolve().parents[2]
CHATTY = """version: 1
name: chatty
root:
  Repeat:
    times: 100000
    child: {Log: {message: "a message long enough to fill a small disk quickly, tick after tick"}}
"""
BOOM = '''from py_trees.common import Status
from bt_runtime.nodes.base import Leaf
from bt_runtime.core.registry import register_node

@register_node("Boom", kind="action")
class Boom(Leaf):
    def update(self):
        if self.now() > 0.05:
            raise RuntimeError("boom from inside a node")
        return Status.RUNNING
'''


def run(folder: Path, tree: str, *options: str, fsize: int | None = None) -> subprocess.CompletedProcess:
    (folder / "t.yaml").write_text(tree)
    limit = None if fsize is None else (lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize)))
    env = {**os.environ, "PYTHONPATH": f"{folder}{os.pathsep}{ROOT}"}
    return subprocess.run([sys.executable, "-m", "bt_runtime", "run", "t.yaml", "--robot", "none", *options],
                          cwd=folder, env=env, preexec_fn=limit, capture_output=True, text=True, timeout=60)


def test_a_flight_log_that_cannot_be_written_names_the_file(tmp_path):
    """F4: `error: [Errno 28] No space left on device`, no file named."""
    done = run(tmp_path, CHATTY, "--log", "run.jsonl", fsize=16384)
    assert done.returncode == EXIT_INVALID, done.stderr
    assert done.stderr.strip() == ("error: cannot write the flight log run.jsonl: File too large; the tree was "
                                   "halted (the log ends at the last tick written)")
    lines = (tmp_path / "run.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["ev"] == "start" and len(lines) > 10


def test_a_node_that_raises_is_named_with_an_exit_status_of_its_own(tmp_path):
    """F5: a traceback and exit status 1, the same as a tree that failed."""
    (tmp_path / "boomplug.py").write_text(BOOM)
    done = run(tmp_path, "version: 1\nname: b\nplugins: [boomplug]\nroot:\n  Parallel:\n    children:\n"
               "      - Wait: {seconds: 5}\n      - Boom: {name: the bomb}\n", "--log", "run.jsonl")
    assert done.returncode == EXIT_CRASHED, done.stderr
    assert "Traceback" not in done.stderr
    assert (f"error: node 'the bomb' raised RuntimeError at {tmp_path / 'boomplug.py'}:9 (in update): boom from "
            "inside a node; the tree was halted; flight log: run.jsonl") in done.stderr
    end = json.loads((tmp_path / "run.jsonl").read_text().splitlines()[-1])
    assert end["ev"] == "end" and end["status"] == "FAILURE"
