"""Property: whatever trajectory a caller hands a driver, and wherever it stops it, no command that leaves
the driver is outside the workspace or over the TCP speed and acceleration limits (issue 15, item 5).

Random trajectories (waypoints inside and outside the workspace, segments from 20 ms to 2 s, tool tilted
up to 60 degrees, an optional stop() part way) go through the public `execute`; what is checked is what
the arm is told: the simulated arm's servo set points each control period, and the servo commands the
emulated xArm controller received over the unmodified vendor SDK. A refusal must send nothing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st
from scipy.interpolate import interp1d
from scipy.spatial.transform import Rotation, Slerp
from xarm_emulated import emulated, servo_targets, wait, wait_until

from drivers.execution import TOLERANCE, TcpTrajectory
from drivers.robot import Limits, TrajectoryRefused
from drivers.sim import CONTROL_DT, SimCell, SimRobot

LIMITS = Limits()
LO, HI = np.array(LIMITS.workspace_min), np.array(LIMITS.workspace_max)
EDGE = 1e-6  # m: rounding at the workspace boundary


@st.composite
def trajectories(draw):
    """(relative waypoints, segment durations, rotation vectors, stop fraction or None)."""
    n = draw(st.integers(1, 4))
    reach = draw(st.sampled_from([0.05, 0.15, 0.35]))   # m: small moves mostly run, large ones mostly leave
    offsets = draw(st.lists(st.tuples(*[st.floats(-reach, reach)] * 3), min_size=n, max_size=n))
    tilts = draw(st.lists(st.tuples(*[st.floats(-0.6, 0.6)] * 3), min_size=n, max_size=n))
    durations = draw(st.lists(st.floats(0.02, 3.0), min_size=n, max_size=n))
    smooth = draw(st.booleans())
    stop_at = draw(st.none() | st.floats(0.1, 0.9))
    return np.array(offsets), np.array(tilts), np.array(durations), smooth, stop_at


def build(start_p, start_o, offsets, tilts, durations, smooth) -> TcpTrajectory:
    """A trajectory from the commanded pose through the drawn waypoints: linear between them, or `smooth`:
    each segment rest to rest with a minimum-jerk time law (so that many fit the limits)."""
    knots_p = np.vstack([start_p, start_p + offsets])
    knots_o = np.vstack([start_o, (Rotation.from_rotvec(tilts) * Rotation.from_quat(start_o)).as_quat()])
    knots_t = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.append(np.arange(0.0, knots_t[-1], 0.01), knots_t[-1])
    u = t
    if smooth:
        k = np.clip(np.searchsorted(knots_t, t, side="right") - 1, 0, len(durations) - 1)
        tau = (t - knots_t[k]) / durations[k]
        u = np.clip(knots_t[k] + durations[k] * (10 * tau**3 - 15 * tau**4 + 6 * tau**5), 0.0, knots_t[-1])
    position = interp1d(knots_t, knots_p, axis=0)(u)
    orientation = Slerp(knots_t, Rotation.from_quat(knots_o))(u).as_quat()
    return TcpTrajectory(t, position, orientation)


def assert_within_limits(positions: np.ndarray, dt: float) -> None:
    """The commanded TCP positions (m), one per period `dt`: inside the workspace, speed and acceleration
    within the limits (finite differences, with the tolerance the driver's own check allows)."""
    assert np.all(positions >= LO - EDGE) and np.all(positions <= HI + EDGE), \
        f"a command left the workspace: {positions.min(0)} .. {positions.max(0)}"
    if len(positions) < 3:
        return
    v = np.diff(positions, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    assert np.linalg.norm(v, axis=1).max() <= LIMITS.max_tcp_speed * TOLERANCE
    assert np.linalg.norm(a, axis=1).max() <= LIMITS.max_tcp_acc * TOLERANCE


class _Record:
    """A cell controller after the robot's: the TCP set point of every control period."""

    def __init__(self, robot: SimRobot):
        self.robot, self.positions = robot, []

    def reset(self) -> None:
        self.positions = []

    def control(self, time: float) -> None:
        self.positions.append(self.robot.commanded_pose()[0])


@pytest.fixture(scope="module")
def sim():
    cell = SimCell()
    robot = SimRobot(cell)
    record = _Record(robot)
    cell.add_controller(record)
    yield cell, robot, record
    cell.close()


def _run_sim(cell, robot, motion, stop_at) -> None:
    steps = 0
    while motion.running:
        if stop_at is not None and motion.progress >= stop_at:
            robot.stop()
            stop_at = None
        cell.step(CONTROL_DT)
        steps += 1
        assert steps < 100_000
    for _ in range(5):               # a braking path ends in the periods after stop()
        cell.step(CONTROL_DT)


# no explain phase: it re-runs a failing example a thousand times, minutes of simulation
PHASES = [Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink]


@settings(max_examples=60, deadline=None, phases=PHASES, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(trajectories())
def test_the_simulated_arm_never_commands_outside_the_limits(sim, drawn):
    cell, robot, record = sim
    offsets, tilts, durations, smooth, stop_at = drawn
    cell.reset()                     # every example starts at home (the robot too), so a failure repeats
    start_p, start_o = robot.commanded_pose()
    record.positions = [start_p]
    try:
        motion = robot.execute(build(start_p, start_o, offsets, tilts, durations, smooth))
    except TrajectoryRefused as exc:
        event(f"refused: {str(exc).split(' ')[0]}")
        cell.step(CONTROL_DT)
        assert np.allclose(record.positions[-1], start_p), "a refused trajectory moved the set point"
        return
    event("executed" if stop_at is None else "executed, stopped part way")
    _run_sim(cell, robot, motion, stop_at)
    assert_within_limits(np.array(record.positions), CONTROL_DT)


@pytest.mark.slow  # the real SDK against the emulated controller, in real time (the simulated arm's test above is not)
@settings(max_examples=15, deadline=None, phases=PHASES)
@given(trajectories())
def test_the_xarm_driver_never_sends_a_servo_command_outside_the_limits(drawn):
    offsets, tilts, durations, smooth, stop_at = drawn
    with emulated() as (emulator, robot):
        emulator.controller.record_servo = True
        state = robot.state()
        try:
            motion = robot.execute(build(state.position, state.orientation, offsets, tilts, durations, smooth))
        except TrajectoryRefused as exc:
            event(f"refused: {str(exc).split(' ')[0]}")
            assert servo_targets(emulator)[1].size == 0, "a refused trajectory sent servo commands"
            return
        event("executed" if stop_at is None else "executed, stopped part way")
        if stop_at is not None:
            wait_until(lambda: motion.progress >= stop_at or not motion.running, 30.0, "progress")
            robot.stop()
        wait(motion, 30.0)
        wait_until(lambda: not robot.state().moving, 3.0, "rest")
        _, targets = servo_targets(emulator)
        assert_within_limits(np.vstack([state.position, targets / 1000.0]), robot.dt)
