"""Driver, runner and monitor as separate processes on loopback; the watchdog stopping the arm."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from bus_fakes import free_port, loopback, wait_for

from bt_runtime.bus.session import Bus

pytestmark = pytest.mark.slow  # several processes or a whole task (make test-fast skips it)

HERE = Path(__file__).parent
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}


def spawn(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV, cwd=HERE)


def states(port: int):
    """A bus connected to the driver on `port` and the list its state messages are appended to."""
    bus = Bus(loopback(connect=[port]))
    got: list[dict] = []
    bus.subscribe(bus.keys.state, got.append, kind="state")
    return bus, got


def listening(port: int) -> bool:
    """Whether something accepts connections on loopback `port`."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
    except OSError:
        return False
    return True


def finish(proc: subprocess.Popen, timeout: float = 15.0) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"process {proc.args} did not end:\n{out}\n{err}") from None
    return proc.returncode, out, err


@pytest.fixture
def driver():
    """A driver process serving a point robot (watchdog 0.3 s); yields its port, then stops it."""
    port = free_port()
    proc = spawn("bus_driver_proc.py", str(port), "0.3")
    bus, got = states(port)
    try:
        wait_for(lambda: got or proc.poll() is not None, 20, "the driver's state")
        assert proc.poll() is None, proc.communicate()
        yield port, proc, got
    finally:
        bus.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            finish(proc)


def test_driver_runner_and_monitor_processes_reach_success(driver):
    driver_port, driver_proc, _ = driver
    monitor_port, runner_port = free_port(), free_port()
    monitor = spawn("-m", "bt_runtime", "monitor", "--no-multicast", "--listen", f"tcp/127.0.0.1:{monitor_port}",
                    "--connect", f"tcp/127.0.0.1:{driver_port}", "--until-done", "--time-limit", "40",
                    "--plain", "--no-color")
    wait_for(lambda: listening(monitor_port) or monitor.poll() is not None, 30, "the monitor to listen")
    with Bus(loopback(connect=[monitor_port])) as rogue:  # a broken publisher must not take the monitor down
        for _ in range(30):   # for 3 s: the monitor's subscription reaches this session some time after it joins
            rogue.put(rogue.keys.bt_status("junk"), b"{not json")
            rogue.put(rogue.keys.bt_status("junk"), b'{"v": 1, "kind": "status", "tree": "junk"}')
            time.sleep(0.1)
    runner = spawn("bus_runner_proc.py", str(runner_port), str(driver_port), str(monitor_port))
    code, out, err = finish(runner, 40)
    assert code == 0, f"runner failed:\n{out}\n{err}"
    assert "runner: SUCCESS" in out
    code, out, err = finish(monitor, 20)
    assert code == 0, f"monitor:\n{out}\n{err}"
    frames = out.split("━━ ")
    assert any("approach" in f and "RUNNING" in f for f in frames), "the monitor never saw the tree running"
    last = frames[-1]
    assert last.startswith("deliver  SUCCESS  [done]"), last
    assert "✔ place (MoveTo)  SUCCESS" in last and '/reached = "place"' in last
    assert "junk" not in out
    assert "ignored a malformed message on cobot/xarm6/bt/junk/status" in err
    driver_proc.send_signal(signal.SIGTERM)
    code, out, _ = finish(driver_proc)
    assert code == 0 and "watchdog stops: 0" in out  # the runner released the arm when it finished


def test_the_driver_stops_the_arm_when_the_lease_holder_is_killed(driver):
    driver_port, driver_proc, got = driver
    client = spawn("bus_client_proc.py", str(driver_port))
    try:
        assert client.stdout.readline().strip() == "moving: running"
        wait_for(lambda: got[-1]["moving"], 5, "the arm to move")
        time.sleep(1.0)  # heartbeats keep the arm moving well past the watchdog period
        assert got[-1]["moving"], "the watchdog stopped an arm whose runner was alive"
        client.kill()
        killed = time.monotonic()
        wait_for(lambda: not got[-1]["moving"], 5, "the watchdog to stop the arm")
        stopped_after = time.monotonic() - killed
    finally:
        client.kill()
        client.communicate()
    assert stopped_after < 0.5, stopped_after  # its session ends with it, and the lease with the session
    motions = got[-1]["motions"]
    assert [m["status"] for m in motions.values()] == ["stopped"]
    driver_proc.send_signal(signal.SIGTERM)
    code, out, err = finish(driver_proc)
    assert "watchdog stops: 1" in out
    assert "ended: its lease ends, stopping the arm" in err
