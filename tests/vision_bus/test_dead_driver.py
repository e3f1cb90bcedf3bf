"""A remote runner whose driver process dies (SIGKILL) or freezes (SIGSTOP) mid-motion: the tree fails with
the cause within 0.5 s, the run exits 1 soon after, and the flight log ends with its `end` record."""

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


def fail_driver_mid_run(tmp_path, sig: int) -> tuple[subprocess.Popen, str, float | None, float, list[dict]]:
    """Run TREE against a simulated driver, send `sig` to the driver 1 s into the motions; (run, stderr, seconds until
    the log shows the tree failing, seconds until the run exited, the log's records)."""
    tree, log = tmp_path / "tree.yaml", tmp_path / "run.jsonl"
    tree.write_text(TREE)
    port = free_port()
    driver = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "driver", "--robot", "sim", "--no-multicast",
                               "--listen", f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True, cwd=ROOT)
    try:
        assert "serving on" in driver.stdout.readline()
        run = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", str(tree), "--robot", "remote", "--log", str(log),
                                "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        started = time.monotonic()            # well into the motions: the tree has ticked for a second
        while not (log.exists() and '"to":"RUNNING"' in log.read_text()) and time.monotonic() - started < 60:
            assert run.poll() is None, run.communicate()
            time.sleep(0.05)
        time.sleep(1.0)
        assert run.poll() is None, run.communicate()
        driver.send_signal(sig)
        hit, failed = time.monotonic(), None
        while run.poll() is None and time.monotonic() - hit < 30:
            if failed is None and log.exists() and '"to":"FAILURE"' in log.read_text():
                failed = time.monotonic() - hit
            time.sleep(0.002)
        _, err = run.communicate(timeout=30)
        took = time.monotonic() - hit
    finally:
        driver.kill()
        driver.communicate()
    return run, err, failed, took, [json.loads(line) for line in log.read_text().splitlines()]


@pytest.mark.parametrize("sig, cause", [(signal.SIGKILL, "driver gone: its bus session ended"),
                                        (signal.SIGSTOP, "driver silent: no state")])
def test_a_dead_driver_fails_the_tree_within_half_a_second_and_the_log_is_complete(tmp_path, sig, cause):
    run, err, failed, took, records = fail_driver_mid_run(tmp_path, sig)
    assert run.returncode == 1, err
    assert failed is not None and failed < 0.5, f"the tree failed {failed} s after the driver died"
    assert took < 2.0, f"the run took {took:.2f} s to end after the driver died"
    assert records[-1]["ev"] == "end" and records[-1]["status"] == "FAILURE"
    assert any(cause in r.get("message", "") for r in records if r["ev"] == "feedback"), records[-5:]
