"""The debugger from the live page (`bt-runtime debug view`, driven in headless Chromium) on a MuJoCo run
over real zenoh: a breakpoint set on the page holds the arm before a MoveTo starts (its joints at rest),
step runs the MoveTo and pauses before the next node, a subtree file's invalid edit is refused with its
FILE:LINE:COLUMN on the page and a valid one is swapped in and drawn, and resume finishes the tree."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from bus_chromium import CHROMIUM, Page
from bus_fakes import free_port, loopback

from bt_runtime.bus.session import Bus
from bt_runtime.core.backend import make_backend
from bt_runtime.core.context import Context
from bt_runtime.observe.status import StatusPublisher
from bt_runtime.run.debugger import Debugger
from bt_runtime.run.runner import Runner
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package: chromium)")

ROOT = Path(__file__).resolve().parents[2]
MAIN = """version: 1
name: reach
include: [parts.yaml]
root:
  Sequence:
    name: job
    children:
      - Wait: {name: settle, seconds: 0.2}
      - MoveTo: {name: reach, pose: {position: [0.36, -0.22, 0.40], orientation: [0.7071, -0.7071, 0.0, 0.0]}}
      - SubTree: {ref: finish, name: finish}
"""
PARTS = """version: 1
subtrees:
  finish:
    root:
      Sequence:
        name: steps
        children:
          - Wait: {name: rest, seconds: 0.2}
"""
BOX = "document.querySelector('#boxes .node[data-path=\"{}\"]')"


def held(cell, seconds: float) -> tuple[float, float]:
    """The largest joint speed (rad/s) and joint travel (rad) of the arm over `seconds` of wall time."""
    start = cell.data.qpos[:6].copy()
    speed = 0.0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        speed = max(speed, float(np.abs(cell.data.qvel[:6]).max()))
        time.sleep(0.02)
    return speed, float(np.abs(cell.data.qpos[:6] - start).max())


@pytest.fixture
def view():
    """`bt-runtime debug view` on a bus port of its own: (bus port, page url)."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "debug", "view", "--port", "0", "--no-multicast",
                             "--listen", f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    line = proc.stdout.readline()
    assert "tree view on http://127.0.0.1:" in line, (line, proc.stderr.read() if proc.poll() is not None else "")
    yield port, line.split(" on ", 1)[1].split(" ", 1)[0]
    proc.terminate()
    proc.communicate(timeout=10)


@pytest.mark.slow
def test_a_breakpoint_set_on_the_page_holds_the_arm_before_a_move_then_step_reload_and_resume(view, tmp_path):
    port, url = view
    (tmp_path / "main.yaml").write_text(MAIN)
    (tmp_path / "parts.yaml").write_text(PARTS)
    backend = make_backend("sim", {"seed": 0})
    cell = backend.services["sim"]
    result: dict = {}
    with Bus(loopback(connect=[port])) as bus:
        tree = build_tree(read_tree(tmp_path / "main.yaml"), {}, Context(clock=backend.clock, services=backend.services))
        debugger = Debugger(tree, bus, lambda: read_tree(tmp_path / "main.yaml"), breakpoints=["settle"])
        runner = Runner(tree, rate=50, observers=[StatusPublisher(bus, tree.name)], debugger=debugger)
        thread = threading.Thread(target=lambda: result.update(run=runner.run()), daemon=True)
        thread.start()
        try:
            with Page(url) as page:
                page.wait_for(f"{BOX.format('job/settle')}?.dataset.paused === 'true'")
                assert page.evaluate("document.getElementById('debug-state').textContent") == "paused before job/settle"
                page.evaluate(f"{BOX.format('job/reach')}.querySelector('.bp').click()")  # the node's own button
                page.wait_for(f"{BOX.format('job/reach')}.dataset.breakpoint === 'true'")
                page.evaluate(f"{BOX.format('job/settle')}.querySelector('.bp').click()")  # clears 'settle'
                page.wait_for(f"{BOX.format('job/settle')}.dataset.breakpoint === 'false'")
                assert debugger.breakpoints == ["job/reach"]
                page.evaluate("document.getElementById('debug-resume').click()")
                page.wait_for(f"{BOX.format('job/reach')}.dataset.paused === 'true'")

                # before the MoveTo starts: not started, no motion, the arm at rest while time passes
                assert page.evaluate(f"{BOX.format('job/reach')}.dataset.status") == "INVALID"
                assert page.evaluate(f"{BOX.format('job/settle')}.dataset.status") == "SUCCESS"
                sim_time = cell.data.time
                speed, travel = held(cell, 1.0)
                assert cell.data.time > sim_time + 0.5  # the simulation ran on while paused
                assert speed < 1e-3 and travel < 1e-4, (speed, travel)
                assert not backend.services["robot"].state().moving
                before = cell.data.qpos[:6].copy()

                # an invalid edit of the subtree file: refused on the page with where it is wrong
                (tmp_path / "parts.yaml").write_text(PARTS.replace("seconds: 0.2", "secs: 0.2"))
                page.evaluate("document.getElementById('debug-reload-button').click()")
                page.wait_for("document.getElementById('debug-reload').dataset.state === 'refused'")
                refusal = page.evaluate("document.getElementById('debug-reload').textContent")
                assert "parts.yaml:8:13: Wait: missing required parameter 'seconds'" in refusal, refusal
                # a valid one: swapped into the instance that has not started, and drawn
                (tmp_path / "parts.yaml").write_text(PARTS.replace(
                    "          - Wait: {name: rest, seconds: 0.2}",
                    "          - Wait: {name: rest, seconds: 0.2}\n          - SetBlackboard: {name: wave, key: /waved, value: yes}"))
                page.evaluate("document.getElementById('debug-reload-button').click()")
                page.wait_for("document.getElementById('debug-reload').dataset.state === 'done'")
                assert "finish changed: swapped job/finish" in page.evaluate("document.getElementById('debug-reload').textContent")
                page.wait_for(f"{BOX.format('job/finish/steps/wave')} !== null")
                assert page.evaluate(f"{BOX.format('job/reach')}.dataset.paused") == "true"  # still paused there

                # step: the MoveTo runs to its end, the tree pauses before the next node that starts
                page.evaluate("document.getElementById('debug-step').click()")
                page.wait_for(f"{BOX.format('job/finish')}?.dataset.paused === 'true'", timeout=60)
                assert page.evaluate(f"{BOX.format('job/reach')}.dataset.status") == "SUCCESS"
                assert np.abs(cell.data.qpos[:6] - before).max() > 0.05  # the arm moved only once stepped
                speed, travel = held(cell, 0.5)
                assert speed < 1e-2 and travel < 1e-3, (speed, travel)

                page.evaluate("document.getElementById('debug-resume').click()")
                thread.join(60)
                page.wait_for("document.getElementById('summary').textContent.includes('(finished)')")
                assert page.evaluate("document.getElementById('debug-state').textContent") == "the run ended"
        finally:
            if thread.is_alive():
                runner.request_stop()
                debugger.resume()
                thread.join(30)
            backend.close()
    assert result["run"].status.name == "SUCCESS"
    assert tree.blackboard.get("/waved") is True  # written by the reloaded subtree
