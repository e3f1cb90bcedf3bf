"""A tree "on the real arm": `bt-runtime run ... --robot xarm --ip HOST` in its own process drives the
emulated controller through the unmodified SDK, with vision over the bus; the world is then checked."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from xarm_emulated import STARVED, emulator_on, in_real_time, next_host, wait_until

from bt_runtime.bus.session import Bus
from drivers.evaluation.predicates import Placed
from drivers.execution import stop_path
from drivers.robot import Limits
from drivers.xarm.robot import XArmRobot
from tests.bus.bus_fakes import free_port, loopback

pytestmark = pytest.mark.slow  # several processes or a whole task (make test-fast skips it)

ROOT = Path(__file__).resolve().parents[2]
SEED = 0


def _run_tree(host: str, port: int, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", "trees/pick_and_place.yaml", "--robot", "xarm",
                             "--ip", host, "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


@contextmanager
def emulated_cell():
    """An emulated arm on its own loopback address whose wrist camera publishes on a bus at `port`."""
    port, host = free_port(), next_host()
    with Bus(loopback(listen=[port])) as bus, emulator_on(host, seed=SEED) as emulator:
        emulator.publish_vision(bus)
        yield emulator, host, port


def test_pick_and_place_on_the_emulated_arm_puts_the_cube_on_the_tray():
    def attempt(starved):
        with emulated_cell() as (emulator, host, port):
            run = _run_tree(host, port, "--time-limit", "120")
            out, err = run.communicate(timeout=240)
            starved += emulator.starved()
            assert run.returncode == 0, out + err
            assert "pick_and_place: SUCCESS" in err
            with emulator.physics.lock:
                placed, why = Placed(emulator.cell, object="red_cube", target="tray").result()
            assert placed, why
    in_real_time(attempt)


def test_sigint_stops_the_arm_before_the_runner_exits():
    def attempt(starved):
        with emulated_cell() as (emulator, host, port):
            run = _run_tree(host, port, "--time-limit", "120")
            try:
                wait_until(lambda: emulator.tcp_speed() > 0.05, 90.0, "the arm moving")
                speed, t_signal = emulator.tcp_speed(), time.monotonic()
                run.send_signal(signal.SIGINT)
                _, err = run.communicate(timeout=30)
            finally:
                run.kill()
            starved += emulator.starved()
            assert run.returncode == 130, err
            rest = emulator.rest_time(t_signal)
            assert rest is not None, "the arm still moves after the runner exited"
            # the floor: the driver's jerk-limited brake within the configured limits, from the fastest the
            # arm went after the signal (it may still have been speeding up when the runner handled it)
            peak = max(v for t, v in emulator.physics.speeds(t_signal) if t <= rest)
            brake = stop_path(np.zeros(3), [0, 0, 0, 1.0], [peak, 0, 0], np.zeros(3), Limits()).duration
            reaction = rest - t_signal - brake   # the signal handled, the tree halted, the stop sent (+ 50 ms at rest)
            assert reaction < 0.2, f"at rest {1000 * (rest - t_signal):.0f} ms after SIGINT at {speed:.2f} m/s, " \
                                   f"peak {peak:.2f} m/s (brake {1000 * brake:.0f} ms)"
            assert len(emulator.controller.moves) == 0
    in_real_time(attempt)


def test_the_emulator_command_serves_injects_faults_and_stops_on_sigterm():
    host = next_host()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "xarm-emulator", "--host", host,
                             "--fault", "collision@4"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    try:
        assert f"xArm emulator on {host}" in proc.stdout.readline()
        robot = XArmRobot(host)
        try:
            assert robot.state().error is None
            wait_until(lambda: robot.state().error_code == 31, 5.0, "the injected collision")
        finally:
            robot.close()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "fault injected: collision at 4 s" in out


def test_a_bad_fault_flag_is_one_clear_message():
    bad = subprocess.run([sys.executable, "-m", "bt_runtime", "xarm-emulator", "--fault", "meteor@3"],
                         capture_output=True, text=True, cwd=ROOT, timeout=30)
    assert bad.returncode == 2 and "--fault 'meteor@3'" in bad.stderr and "Traceback" not in bad.stderr



def test_the_emulators_start_up_hint_runs_a_tree_as_printed():
    """The README's way: start the emulator with --vision, then run what it prints (FILE a task tree)."""
    def attempt(starved):
        host, port = next_host(), free_port()
        emulator = subprocess.Popen([sys.executable, "-m", "bt_runtime", "xarm-emulator", "--host", host,
                                     "--vision", "--no-multicast", "--listen", f"tcp/127.0.0.1:{port}"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        try:
            hint = emulator.stdout.readline()
            command = hint.split("`")[1].replace("FILE", "trees/pick_and_place.yaml").split()
            run = subprocess.run([sys.executable, "-m", "bt_runtime", *command[1:], "--time-limit", "120"],
                                 capture_output=True, text=True, cwd=ROOT, timeout=240)
        finally:
            emulator.send_signal(signal.SIGTERM)
            _, log = emulator.communicate(timeout=10)
        starved += [line for line in log.splitlines() if STARVED in line]
        assert command[:2] == ["bt-runtime", "run"], hint
        assert run.returncode == 0 and "pick_and_place: SUCCESS" in run.stderr, run.stderr[-2000:]
    in_real_time(attempt)
