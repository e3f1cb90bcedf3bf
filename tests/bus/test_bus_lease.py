"""The arm's lease with real zenoh sessions against `bt-runtime serve driver --robot sim`: only its holder
commands and releases it, another client is refused with the holder's name, and a tick loop that stalls
(while other threads of its process run on) lets the lease expire and the driver stop the arm."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from bus_fakes import free_port, loopback, wait_for

from bt_runtime import Runner, load_tree
from bt_runtime.bus.session import Bus
from bt_runtime.core.clock import WallClock
from bt_runtime.core.context import Context
from drivers.remote import WATCHDOG_S, RemoteRobot
from drivers.robot import RobotError

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "core"))
import core_test_nodes  # noqa: E402  (registers Block)

DOWN = [0.0, 1.0, 0.0, 0.0]  # tool pointing down (xyzw)


@pytest.fixture(scope="module")
def driver():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "driver", "--robot", "sim", "--no-multicast",
                             "--listen", f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    assert "serving on" in proc.stdout.readline(), proc.stderr.read()
    yield port
    proc.kill()
    proc.communicate()


@pytest.fixture
def session(driver):
    buses = []

    def join() -> Bus:
        buses.append(Bus(loopback(connect=[driver])))
        return buses[-1]
    yield join
    for bus in buses:
        bus.close()


def raw(bus: Bus, client: str, op: str, lease: str | None = None, **args) -> dict:
    msg = {"v": 1, "kind": "command", "client": client, "op": op, "args": args}
    if lease:
        msg["lease"] = lease
    return bus.query(bus.keys.command, msg, timeout=2.0, kind="reply")[0]


def test_another_client_is_refused_naming_the_holder_and_only_the_holder_releases(session):
    runner, intruder = RemoteRobot(session(), client="runner"), session()
    start = runner.state()
    motion = runner.move_to(start.position + [0.0, 0.08, 0.0], start.orientation, speed=0.04)
    lease = runner.lease
    for op, args in (("move_to", {"position": [0.4, 0.0, 0.3], "orientation": DOWN}), ("gripper", {"position": 0}),
                     ("acquire", {}), ("release", {})):
        reply = raw(intruder, "intruder", op, **args)
        assert reply == {**reply, "ok": False, "error": f"'{op}' refused: the arm is leased by runner"}
    assert not raw(intruder, "runner", "release", lease="f" * 32)["ok"]  # the holder's name is not enough
    for _ in range(20):
        runner.heartbeat()
        time.sleep(0.05)
    assert motion.running, "a refused command or a spoofed release stopped the holder's motion"
    runner.close()  # the holder's release: the arm stops and anyone may acquire
    assert motion.status == "stopped"
    late = RemoteRobot(session(), client="late")  # joined first: "next" sends no heartbeat, so its lease
    other = RemoteRobot(intruder, client="next")   # lasts only the watchdog's 0.3 s
    assert other.acquire() != lease
    wait_for(lambda: not other.state().moving, what="the arm at rest after the release's stop")
    here = other.state()
    moving = other.move_to(here.position + [0.0, -0.08, 0.0], here.orientation, speed=0.04)
    late.stop()   # a monitor or a second operator: anyone may stop the arm, the holder's motion ends stopped
    wait_for(lambda: moving.status == "stopped", what="the holder's motion stopped")
    with pytest.raises(RobotError, match="'acquire' refused: the arm is leased by next"):
        late.move_to(here.position, here.orientation)   # moving it is still the holder's alone
    other.close()


def test_a_stalled_tick_loop_lets_the_lease_expire_and_the_driver_stop_the_arm(session, tmp_path):
    """The heartbeats come from the ticking thread: a node blocking its tick for 1.5 s, while a thread of
    the same process keeps running, is a silent runner to the driver."""
    bus, watcher = session(), session()
    moving: list[tuple[float, bool]] = []
    watcher.subscribe(watcher.keys.state, lambda m: moving.append((time.monotonic(), m["moving"])), kind="state")
    busy = threading.Event()
    threading.Thread(target=lambda: [time.sleep(0.01) for _ in iter(busy.is_set, True)], daemon=True).start()
    robot = RemoteRobot(bus, client="stalling-runner")
    deadline = time.monotonic() + 3.0   # the test before may leave the arm braking: a move would be refused
    while robot.state().moving and time.monotonic() < deadline:
        time.sleep(0.02)
    p = robot.state().position
    path = tmp_path / "tree.yaml"
    path.write_text(f"""version: 1
plugins: [core_test_nodes]
root:
  Parallel:
    children:
      - MoveTo: {{pose: {{position: [{p[0]:.4f}, {p[1] + 0.1:.4f}, {p[2]:.4f}]}}, speed: 0.04}}
      - Sequence: {{children: [Wait: {{seconds: 1.0}}, Block: {{seconds: 1.5}}]}}
""")
    core_test_nodes.BLOCKED.clear()
    tree = load_tree(path, context=Context(clock=WallClock(), services={"robot": robot}, tick_hooks=[robot.heartbeat]))
    result = Runner(tree, rate=50, time_limit=10).run()
    busy.set()
    robot.close()
    assert core_test_nodes.BLOCKED, f"the tree ended before the block: {result.reason}: " + \
        str([(n.name, n.status.name, n.feedback_message) for n in tree.root.iterate()])
    blocked = core_test_nodes.BLOCKED[0]
    assert any(m for t, m in moving if t < blocked), "the arm never moved before the block"
    at_rest = next(t for t, m in moving if t > blocked and not m) - blocked
    # not before the lease expired (the last heartbeat came at most a tick before the block); the emergency
    # stop from 0.04 m/s then takes 0.04 s
    assert WATCHDOG_S < at_rest < 1.0, f"the arm came to rest {at_rest:.2f} s into the 1.5 s block"
    assert result.status.name == "FAILURE"
    feedback = [n.feedback_message for n in tree.root.iterate() if n.name == "MoveTo"]
    assert feedback and "move stopped" in feedback[0], feedback
    wait_for(lambda: not moving[-1][1], 1, "the arm at rest")


def test_bt_runtime_stop_from_another_process_stops_a_leased_arm(session, driver):
    """A monitor or a second operator stops the arm a runner holds: `bt-runtime stop` on the bus."""
    runner = RemoteRobot(session(), client="runner")
    wait_for(lambda: not runner.state().moving, what="the arm at rest after the tests before")
    here = runner.state()
    motion = runner.move_to(here.position + [0.0, 0.08, 0.0], here.orientation, speed=0.04)
    done = subprocess.run([sys.executable, "-m", "bt_runtime", "stop", "--no-multicast", "--connect",
                           f"tcp/127.0.0.1:{driver}"], capture_output=True, text=True, cwd=ROOT, timeout=30)
    assert done.returncode == 0 and "stopped the arm" in done.stdout, done.stderr
    wait_for(lambda: motion.status == "stopped", what="the holder's motion stopped")
    runner.close()
