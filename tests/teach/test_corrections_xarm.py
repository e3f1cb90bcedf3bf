"""A run's correction on the real arm from the command line: `bt-runtime run TREE --robot xarm --ip HOST
--realtime --corrections` in a process of its own drives the emulated controller through the unmodified SDK;
the page's Take over (its HTTP API, as the page's button sends it) stops the running PICK and hands the arm
over in free drive, the person guides it by hand (the emulator's teaching mode), Done keeps the correction
and the tree goes on. The page's renderer is made before the driver connects: made after, it stalled the
process past the driver's link watchdog and the run's first motion was refused."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from page_driver import corrections_run
from test_corrections_stop import TREE
from test_teach_page import guide_base

from bt_runtime.bus.session import Bus
from drivers.teach.client import PageClient
from skills.demos import load_demos
from tests.bus.bus_fakes import free_port, loopback

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "drivers"))
from xarm_emulated import emulator_on, next_host  # noqa: E402

pytestmark = pytest.mark.slow   # the emulated controller's real-time loop beside a run in its own process

RATE = 50


@contextmanager
def taken_over(tmp_path):
    """`run` of TREE on an emulated xArm with the page beside it, its PICK taken over (the page's HTTP API);
    yields the emulator, the page, the run's process and the state when the arm was handed over."""
    (tmp_path / "one_pick.yaml").write_text(TREE)
    port, host = free_port(), next_host()
    robot = ("xarm", "--ip", host, "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}")
    with Bus(loopback(listen=[port])), emulator_on(host) as emulator, \
            corrections_run(tmp_path / "one_pick.yaml", "--rate", str(RATE), "--time-limit", "120",
                            "--corrections-out", str(tmp_path / "corrections"), robot=robot) as (url, proc):
        page = PageClient(url)
        assert page.state()["robot"] == "xarm"
        page.wait(lambda s: s["phase"] == "running" and s["samples"] > 10, "the pick's learned motion", 120)
        page.command("takeover")
        handed = page.wait(lambda s: s["phase"] == "correcting", "the arm stopped and handed over", 30)
        assert emulator.controller.mode == 2                      # free drive: the controller's teaching mode
        yield emulator, page, proc, handed


def test_a_run_on_the_real_arm_is_corrected_by_hand_in_free_drive(tmp_path):
    with taken_over(tmp_path) as (emulator, page, proc, handed):
        guide_base(emulator)
        page.command("done")
        out, err = proc.communicate(timeout=120)
        assert emulator.controller.mode == 1                      # servo control again before the node ended
    assert proc.returncode == 0, out[-2000:] + err[-3000:]
    assert "one_pick: SUCCESS" in err
    assert "no report from the xArm" not in err
    kept = sorted((tmp_path / "corrections" / "pick").glob("*.csv"))
    assert [f.name for f in kept] == ["pick_correction_000.csv"]
    demo = load_demos(kept[0])[0]
    # sampled after every tick, timed by the arm's measurements in wall time: the run's rate, a tick that
    # overran caught up at once
    spacing = np.diff(demo.t)
    assert abs(np.median(spacing) - 1 / RATE) < 0.5e-3 and spacing.max() < 0.2, \
        f"largest gap {spacing.max():.3f} s at sample {spacing.argmax()} of {len(spacing)}"
    # the guided turn of the base (0.3 rad: about 0.1 m at the TCP) is in the take, after the skill's motion
    assert np.linalg.norm(demo.y[-1, :3] - np.asarray(handed["tcp"]["position"])) > 0.05


def test_an_interrupt_while_the_person_guides_the_arm_takes_it_out_of_free_drive_before_the_run_exits(tmp_path):
    with taken_over(tmp_path) as (emulator, _page, proc, _handed):
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        mode = emulator.controller.mode
    assert proc.returncode == 130, err[-3000:]
    assert mode != 2, "the run exited with the arm still in free drive"
    assert not list(tmp_path.rglob("*.csv"))   # a correction not finished is not kept


def test_an_unreachable_arm_is_one_message_and_the_prepared_page_does_not_hold_the_process(tmp_path):
    (tmp_path / "one_pick.yaml").write_text(TREE)
    start = time.monotonic()
    run = subprocess.run([sys.executable, "-m", "bt_runtime", "run", str(tmp_path / "one_pick.yaml"), "--robot",
                          "xarm", "--ip", next_host(), "--realtime", "--rate", str(RATE), "--corrections", "0"],
                         capture_output=True, text=True, timeout=120, cwd=Path(__file__).resolve().parents[2])
    assert run.returncode == 2, run.stderr[-2000:]
    assert "cannot connect to the xArm at" in run.stderr and "Traceback" not in run.stderr
    assert time.monotonic() - start < 60
