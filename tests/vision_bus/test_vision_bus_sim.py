"""`serve driver --robot sim --vision` in its own process on loopback: objects from the simulated wrist camera match
the cell's ground truth, and `run --robot remote` picks and places against it."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bt_runtime.bus.session import Bus
from drivers.remote import RemoteRobot
from drivers.sim import SimCell
from perception.remote import RemoteVision
from tests.bus.bus_fakes import free_port, loopback, wait_for

pytestmark = pytest.mark.slow  # several processes or a whole task (make test-fast skips it)

ROOT = Path(__file__).resolve().parents[2]
# The processes share two cores with the rest of the suite and may be starved for seconds (measured: the
# runner heard no state for 5 s at load average 16): the driver's watchdog and the runner's patience with
# a silent driver get STARVATION_S here. Their production defaults (0.5 s each) and what they do when they
# fire are tested in tests/bus and tests/vision_bus/test_dead_driver.py.
STARVATION_S = "20"
LOOK_AT_THE_CUBES = ([0.36, -0.22, 0.40], [0.7071, -0.7071, 0.0, 0.0])  # over the cubes, tool down


@pytest.fixture(scope="module")
def driver():
    """The simulated driver with vision, seed 0; yields its port; on the way out it must stop cleanly."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "driver", "--robot", "sim", "--vision", "--seed", "0",
                             "--watchdog", STARVATION_S, "--no-multicast", "--listen", f"tcp/127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        assert "state at 100 Hz, watchdog 20 s, objects at 10 Hz of sim time" in line, proc.stderr.read()
        yield port
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            _, err = proc.communicate(timeout=60)  # a bound on a hang: a starved driver may take a while to stop
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    assert proc.returncode == 0 and "Traceback" not in err and "vision stopped" not in err, err


def test_the_driver_publishes_what_the_wrist_camera_sees_where_it_is(driver):
    truth = SimCell(seed=0).object_pose("red_cube")[0]
    with Bus(loopback(connect=[driver])) as bus:
        got: list[tuple[float, dict]] = []
        bus.subscribe(bus.keys.vision_objects, lambda m: got.append((time.monotonic(), m)), kind="objects")
        vision = RemoteVision(bus)
        robot = RemoteRobot(bus)
        try:
            motion = robot.move_to(*LOOK_AT_THE_CUBES)
            wait_for(lambda: robot.heartbeat() or not motion.running, 15, "the arm to reach the survey pose")
            assert motion.status == "done", motion.error
            wait_for(lambda: vision.visible("red_cube", 0.3), 5, "the red cube")
            start = len(got)
            time.sleep(1.0)
            (t0, _), (t1, _) = got[start], got[-1]
            rate = (len(got) - start - 1) / (t1 - t0)
            red = vision.locate("red_cube", 0.3)
        finally:
            robot.close()
            vision.close()
    assert 4.0 <= rate <= 11.0, rate  # 10 Hz of sim time, paced to wall time; frames skipped under load
    assert np.linalg.norm(red.position - truth) < 0.01, (red.position, truth)
    assert red.confidence > 0.5 and got[-1][1]["frame"] == "base"
    assert {"red_cube", "green_cube", "blue_cube"} <= {o.name for o in vision.objects()}


def test_run_remote_picks_and_places_with_vision_on_the_bus(driver):
    run = subprocess.run([sys.executable, "-m", "bt_runtime", "run", "trees/pick_and_place.yaml", "--robot", "remote",
                          "--driver-timeout", STARVATION_S, "--time-limit", "120", "--no-multicast",
                          "--connect", f"tcp/127.0.0.1:{driver}"], capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "pick_and_place: SUCCESS" in run.stderr  # the run's summary goes to stderr
