"""RemoteRobot against a RobotServer (in one process on a LocalBus): commands, motions, errors, watchdog."""

from __future__ import annotations

import time

import numpy as np
import pytest
from bus_fakes import Served, wait_until

from bt_runtime.bus.session import LocalBus
from bt_runtime.util.errors import UserError
from drivers.remote import RemoteRobot, make_remote
from drivers.robot import RobotError, TrajectoryRefused


@pytest.fixture
def served():
    s = Served()
    yield s
    s.close()


def test_motion_progresses_through_state_messages(served):
    robot = RemoteRobot(served.bus, heartbeat_s=0.05)
    assert robot.limits == served.robot.limits
    motion = robot.move_to([0.35, 0.0, 0.3], [1, 0, 0, 0])
    assert motion.running and motion.duration == pytest.approx(0.1)
    assert wait_until(lambda: not motion.running)
    assert motion.status == "done" and motion.progress == 1.0
    np.testing.assert_allclose(robot.state().position, [0.35, 0.0, 0.3])
    assert robot.gripper(200).status == "done"
    assert wait_until(lambda: robot.state().gripper == 200)  # the next state message shows it
    robot.close()
    assert served.server.lease is None and served.server.watchdog_stops == 0


def test_refusals_and_errors_keep_their_type(served):
    robot = RemoteRobot(served.bus)
    with pytest.raises(TrajectoryRefused, match="outside the workspace"):
        robot.move_to([2.0, 0, 0], [1, 0, 0, 0])
    with pytest.raises(RobotError, match="bad arguments for 'gripper'"):
        robot._command("gripper", width=3)
    with pytest.raises(RobotError, match="unknown driver command 'teleport'"):
        robot._command("teleport")
    robot.close()


def test_execute_sends_the_trajectory(served):
    robot = RemoteRobot(served.bus)

    class Trajectory:
        t = np.linspace(0, 1, 5)
        position = np.linspace([0.3, 0, 0.3], [0.32, 0.01, 0.3], 5)
        orientation = np.tile([1.0, 0, 0, 0], (5, 1))
    motion = robot.execute(Trajectory())
    assert wait_until(lambda: motion.status == "done")
    np.testing.assert_allclose(robot.state().position, [0.32, 0.01, 0.3])
    robot.close()


def beat_for(robot, seconds: float) -> None:
    """What the runner's tick loop does: heartbeats from this thread, for `seconds`."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        robot.heartbeat()
        time.sleep(0.01)


def test_heartbeats_keep_the_watchdog_quiet_and_silence_trips_it(served):
    robot = RemoteRobot(served.bus, heartbeat_s=0.05)
    motion = robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    beat_for(robot, 0.6)  # three watchdog periods
    assert motion.running and served.server.watchdog_stops == 0
    # no more heartbeats, as if the tick loop hung (the client has no thread of its own that would beat)
    assert wait_until(lambda: served.server.watchdog_stops == 1, 2.0)
    assert wait_until(lambda: served.robot.stops == 1)
    assert served.server.lease is None
    with pytest.raises(RobotError, match=f"the lease of {robot.client} expired .no heartbeat for 0.2. s. and the arm was stopped"):
        robot.move_to([0.35, 0.0, 0.3], [1, 0, 0, 0])


def test_stale_or_missing_state_is_a_robot_error(served):
    robot = RemoteRobot(served.bus)
    robot.state()
    served.close()
    time.sleep(0.6)
    with pytest.raises(RobotError, match="is 0.[0-9]+ s old: driver silent"):
        robot.state()
    lonely = LocalBus()
    with pytest.raises(RobotError, match="no driver answered on cobot/xarm6/driver/command"):
        RemoteRobot(lonely, timeout=0.2)


def test_make_remote_without_a_driver_is_a_user_error():
    with pytest.raises(UserError, match="remote robot: no driver answered"):
        make_remote({"multicast": False, "prefix": "test/nodriver", "listen": ["tcp/127.0.0.1:0"]})


def test_make_remote_takes_its_reply_timeout_from_the_driver_timeout_option():
    """`run --robot remote --driver-timeout S` (a starved test machine's setting) also stretches the reply timeout."""
    with pytest.raises(UserError, match=r"no driver answered on test/nodriver/driver/command within 2.5 s"):
        make_remote({"multicast": False, "prefix": "test/nodriver", "listen": ["tcp/127.0.0.1:0"], "driver_timeout": 2.5})


def test_a_limits_query_takes_no_ownership(served):
    """D16: a read-only query from another client made it the owner, and the watchdog then stopped the
    runner's motion for want of that client's heartbeats."""
    robot = RemoteRobot(served.bus, heartbeat_s=0.05)
    motion = robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    observer = {"v": 1, "kind": "command", "client": "read-only-observer", "op": "limits", "args": {}}
    assert served.bus.query(served.bus.keys.command, observer, timeout=1.0, kind="reply")[0]["ok"]
    assert served.server.lease.holder == robot.client
    beat_for(robot, 0.5)  # over two watchdog periods
    assert motion.running and served.server.watchdog_stops == 0
    robot.close()


def test_a_dead_driver_fails_the_running_motion_within_the_stale_time(served):
    """D20: a runner whose driver died mid-motion stayed RUNNING for 11 minutes."""
    robot = RemoteRobot(served.bus, heartbeat_s=0.05, stale_s=0.3)
    motion = robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    assert motion.running
    served.close()  # the driver goes silent: no more state messages
    died = time.monotonic()
    assert wait_until(lambda: robot.heartbeat() or not motion.running, 2.0)
    assert time.monotonic() - died < 0.5
    assert motion.status == "error" and "driver silent" in motion.error


def test_commands_to_a_dead_driver_fail_at_once_and_close_does_not_wait(served):
    """D20: each command to a dead driver waited out the 2 s query timeout (stop and release on close too)."""
    robot = RemoteRobot(served.bus, heartbeat_s=0.05, stale_s=0.3)
    robot.state()
    served.close()
    time.sleep(0.4)
    t0 = time.monotonic()
    with pytest.raises(RobotError, match="driver silent"):
        robot.move_to([0.35, 0.0, 0.3], [1, 0, 0, 0])
    robot.close()
    assert time.monotonic() - t0 < 0.3


def command(bus, client: str, op: str, lease: str | None = None, **args) -> dict:
    msg = {"v": 1, "kind": "command", "client": client, "op": op, "args": args}
    if lease is not None:
        msg["lease"] = lease
    return bus.query(bus.keys.command, msg, timeout=1.0, kind="reply")[0]


def test_only_the_lease_holder_commands_and_releases(served):
    """D15 and D17: any client could move the arm, and a release in the runner's name disarmed the watchdog."""
    robot = RemoteRobot(served.bus, client="runner", heartbeat_s=0.05)
    motion = robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    holder = served.server.lease
    assert holder.holder == "runner" and holder.token == robot.lease
    for op, args in (("move_to", {"position": [0.3, 0, 0.3], "orientation": [1, 0, 0, 0]}),
                     ("acquire", {}), ("release", {})):
        reply = command(served.bus, "intruder", op, **args)
        assert not reply["ok"] and reply["error"] == f"'{op}' refused: the arm is leased by runner", reply
    spoofed = command(served.bus, "runner", "release", lease="0" * 32)  # the holder's name without its token
    assert not spoofed["ok"] and "a lease token that is not the current one" in spoofed["error"]
    served.bus.put(served.bus.keys.heartbeat, {"v": 1, "kind": "heartbeat", "client": "runner", "time": 0.0})
    assert served.server.lease is holder and motion.running and served.robot.stops == 0
    # the spoofed heartbeat (no token) renews nothing: the holder's silence still stops the arm
    assert wait_until(lambda: served.server.watchdog_stops == 1, 1.0)
    assert served.robot.stops == 1


def test_anyone_may_stop_a_leased_arm_and_the_lease_stays_the_holders(served):
    """A monitor or a second operator stops the arm (`bt-runtime stop`); moving it stays the holder's."""
    robot = RemoteRobot(served.bus, client="runner", heartbeat_s=0.05)
    robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    holder = served.server.lease
    assert command(served.bus, "monitor", "stop")["ok"] and served.robot.stops == 1
    assert served.server.lease is holder
    moved = command(served.bus, "monitor", "move_to", position=[0.3, 0, 0.3], orientation=[1, 0, 0, 0])
    assert not moved["ok"] and moved["error"] == "'move_to' refused: the arm is leased by runner"
    robot.close()


def test_the_lease_ends_with_its_holders_bus_session(served):
    robot = RemoteRobot(served.bus, client="runner")
    motion = robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    assert motion.running
    robot._holding.undeclare()  # what zenoh does when the holder's session ends or its link is lost
    assert served.server.lease is None and served.robot.stops == 1 and served.server.watchdog_stops == 1
    with pytest.raises(RobotError, match="the lease of runner ended with its bus session and the arm was stopped"):
        robot.move_to([0.35, 0.0, 0.3], [1, 0, 0, 0])


def test_release_ends_the_lease_and_stops_the_arm(served):
    first = RemoteRobot(served.bus, client="first")
    motion = first.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
    assert motion.running
    first.close()
    assert served.server.lease is None and served.robot.stops == 1 and motion.status == "stopped"
    second = RemoteRobot(served.bus, client="second")
    second.move_to([0.35, 0.0, 0.3], [1, 0, 0, 0])
    assert served.server.lease.holder == "second"
    reply = command(served.bus, "first", "move_to", lease=first.lease, position=[0.3, 0, 0.3], orientation=[1, 0, 0, 0])
    assert not reply["ok"] and reply["error"] == "'move_to' refused: the arm is leased by second"
    second.close()
    reply = command(served.bus, "anyone", "move_to", position=[0.3, 0, 0.3], orientation=[1, 0, 0, 0])
    assert not reply["ok"] and reply["error"] == "'move_to' refused: the arm is not leased (send 'acquire' first)"


def test_a_large_command_is_read_only_from_the_lease_holder(served):
    """Decoding a 30 MB payload held the driver's state up for 0.5-0.7 s (bench/faults.py, hostile
    messages): without the lease's token beside it, a command over 64 KB is refused before it is decoded."""
    robot = RemoteRobot(served.bus, client="runner")
    robot.acquire()
    big = {"t": [i / 100 for i in range(6000)], "position": [[0.3, 0.0, 0.3]] * 6000,
           "orientation": [[1.0, 0.0, 0.0, 0.0]] * 6000}
    reply = command(served.bus, "intruder", "limits", junk="x" * 100_000)
    assert not reply["ok"] and "bytes is read only from the lease holder" in reply["error"]
    reply = command(served.bus, "runner", "execute", lease=robot.lease, **big)  # the token, not as attachment
    assert not reply["ok"] and "read only from the lease holder" in reply["error"]
    motion = robot._motion(robot._command("execute", **big))  # the holder's: decoded and run
    assert motion.running
    robot.close()
