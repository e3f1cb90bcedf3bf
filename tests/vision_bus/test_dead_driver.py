"""A remote runner whose driver process dies mid-motion (SIGKILL): the tree fails with the cause, the run
exits 1 soon after, and the flight log ends with its `end` record."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.bus.bus_fakes import free_port

pytestmark = pytest.mark.slow  # several processes or a whole task (make test-fast skips it)

ROOT = Path(__file__).resolve().parents[2]
TREE = """version: 1
name: back_and_forth
root:
  Repeat:
    times: 50
    child:
      Sequence:
        children:
          - MoveTo: {pose: {position: [0.45, 0.15, 0.30], orientation: [1.0, 0.0, 0.0, 0.0]}, speed: 0.1}
          - MoveTo: {pose: {position: [0.35, -0.15, 0.30], orientation: [1.0, 0.0, 0.0, 0.0]}, speed: 0.1}
"""


def test_a_killed_driver_fails_the_run_within_a_second_and_the_log_is_complete(tmp_path):
    tree, log = tmp_path / "tree.yaml", tmp_path / "run.jsonl"
    tree.write_text(TREE)
    port = free_port()
    driver = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "driver", "--sim", "--no-multicast",
                               "--listen", f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert "serving on" in driver.stdout.readline(), driver.stderr.read()
        run = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", str(tree), "--remote", "--log", str(log),
                                "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        time.sleep(4.0)                       # well into the motions
        assert run.poll() is None, run.communicate()
        driver.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        _, err = run.communicate(timeout=30)
        took = time.monotonic() - killed
    finally:
        driver.kill()
        driver.communicate()
    assert run.returncode == 1, err
    assert took < 1.5, f"the run took {took:.2f} s to end after the driver died"
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert records[-1]["ev"] == "end" and records[-1]["status"] == "FAILURE"
    assert any("driver silent" in r.get("message", "") for r in records if r["ev"] == "feedback")
