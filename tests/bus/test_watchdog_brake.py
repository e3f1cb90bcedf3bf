"""The driver's watchdog stops the simulated arm at once: a lease that expires (a frozen runner) or whose
holder's session ends brakes at the acceleration limits without the jerk ramp of a planned stop, so the arm
moving at 0.1 m/s rests within 0.1 s of simulated time (0.21 s along the jerk limit: a frozen runner's arm
rested 0.55 s after the freeze with the 0.3 s watchdog, over the 0.5 s goal)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from bt_runtime.bus.session import LocalBus
from drivers.remote import RobotServer
from drivers.robot import Limits
from drivers.sim import SimCell, SimRobot
from drivers.sim.cell import CONTROL_DT

SPEED = 0.1  # m/s: the fault matrix's motion (bench/faults.py)


def command(bus, op: str, lease: str | None = None, **args) -> dict:
    msg = {"v": 1, "kind": "command", "client": "runner", "op": op, "args": args, **({"lease": lease} if lease else {})}
    reply = bus.query(bus.keys.command, msg, timeout=2.0, kind="reply")[0]
    assert reply["ok"], reply
    return reply.get("result") or {}


@pytest.fixture
def served():
    """A SimRobot served on a LocalBus (watchdog 0.1 s), cruising at SPEED under a lease nobody renews."""
    cell = SimCell()
    robot = SimRobot(cell)
    bus = LocalBus()
    server = RobotServer(robot, bus, watchdog_s=0.1)
    lease = command(bus, "acquire")["lease"]
    p, o = robot.commanded_pose()
    command(bus, "move_to", lease, position=(p + [0.15, 0.0, 0.0]).tolist(), orientation=o.tolist(), speed=SPEED)
    cell.step(0.5)  # past the ramp: cruising
    yield cell, robot, server
    cell.close()
    bus.close()


def rest_time(cell: SimCell, robot: SimRobot) -> tuple[float, np.ndarray]:
    """Simulated seconds until the arm's state says it rests, and the TCP speeds on the way (m/s)."""
    t0, positions = cell.time, [robot.state().position]
    while robot.state().moving and cell.time - t0 < 2.0:
        cell.step(CONTROL_DT)
        positions.append(robot.state().position)
    return cell.time - t0, np.linalg.norm(np.diff(positions, axis=0), axis=1) / CONTROL_DT


def test_an_expired_lease_brakes_from_cruise_to_rest_within_a_tenth_of_a_second(served):
    cell, robot, server = served
    assert abs(np.linalg.norm(robot.state().position - robot.commanded_pose()[0])) < 0.01
    end = time.monotonic() + 2.0
    while server.lease is not None and time.monotonic() < end:  # the serving loop's polls; no heartbeat
        server.poll()
        time.sleep(0.01)
    assert server.watchdog_stops == 1 and server.lease is None
    seconds, speeds = rest_time(cell, robot)
    assert seconds <= 0.1, f"the arm rested {seconds:.2f} s after the watchdog's stop"
    assert speeds[0] > 0.8 * SPEED                      # it was cruising: no jump to rest
    accelerations = np.abs(np.diff(speeds)) / CONTROL_DT
    assert accelerations.max() < 1.25 * Limits().max_tcp_acc  # within the limit (servo tracking aside)


def test_an_ended_holder_session_brakes_as_fast(served):
    cell, robot, server = served
    server._on_holder(f"{server.bus.keys.lease_holder}/{server.lease.id}", alive=False)
    assert server.lease is None
    assert rest_time(cell, robot)[0] <= 0.1


def test_a_planned_stop_keeps_its_jerk_ramp_and_an_emergency_overrides_it(served):
    cell, robot, _ = served
    robot.stop()
    cell.step(0.03)
    robot.stop()                      # a second stop changes nothing
    assert robot.state().moving
    robot.emergency_stop()            # the planned brake (0.2 s from 0.1 m/s) is cut short
    assert rest_time(cell, robot)[0] <= 0.1
