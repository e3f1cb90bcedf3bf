"""The arm stops obeying the driver: another vendor-SDK client (the unmodified xarm-python-sdk, as xArm
Studio, a safeguard input or a second program would) pauses, stops, reconfigures or commands the emulated
controller while the driver runs. The driver must end its motion at once naming the cause, never call it
done, hold the arm so that a resume by anyone moves nothing, and never re-arm it itself."""

from __future__ import annotations

import time

import numpy as np
import pytest
from xarm.wrapper import XArmAPI
from xarm_emulated import STREAM_PEAK, emulated, peak_speed, servo_targets, wait, wait_until

from drivers.robot import RobotError

pytestmark = pytest.mark.slow  # the real SDK against the emulated controller, in real time


@pytest.fixture
def arm():
    with emulated() as (emulator, robot):
        emulator.controller.record_servo = True
        other = XArmAPI(robot.ip, is_radian=False, check_is_pause=False)   # a second client of the controller
        try:
            yield emulator, robot, other
        finally:
            other.disconnect()


def _stream(robot, dx: float = 0.25):
    state = robot.state()
    motion = robot.move_to(state.position + [dx, 0.0, 0.0], state.orientation)
    wait_until(lambda: motion.progress > 0.3, 5.0, "30 % of the motion")
    return motion


def _latched(robot, cause: str):
    """Wait until the robot's state names `cause`; a motion is then refused naming it. The state."""
    wait_until(lambda: cause in (robot.state().error or ""), 1.0, cause)
    state = robot.state()
    with pytest.raises(RobotError, match=cause):
        robot.move_to(state.position + [0.02, 0.0, 0.0], state.orientation)
    return state


def test_a_pause_mid_stream_ends_the_motion_holds_the_arm_and_a_resume_moves_nothing(arm):
    emulator, robot, other = arm
    state = robot.state()
    motion = _stream(robot)
    t_pause = time.monotonic()
    other.set_state(3)
    wait_until(lambda: not motion.running, 0.5, "the motion ended")
    assert time.monotonic() - t_pause < 0.05
    assert motion.status == "interrupted" and "paused by someone else" in motion.error
    assert np.linalg.norm(robot.state().position - (state.position + [0.25, 0, 0])) > 0.1   # short of the goal
    wait_until(lambda: emulator.rest_time(t_pause) is not None, 2.0, "the arm at rest")
    time.sleep(0.3)
    _, targets = servo_targets(emulator)
    _, rest_position, _ = emulator.arm.measured()
    assert np.linalg.norm(targets[-1] / 1000.0 - rest_position) < 1e-3   # the latest target is where it rests
    assert "paused by someone else" in robot.state().error
    t_resume = time.monotonic()
    other.set_state(0)                                                    # the safeguard released, by anyone
    time.sleep(1.0)
    _, after, _ = emulator.arm.measured()
    peak = peak_speed(emulator, t_resume)
    assert peak <= robot.limits.max_tcp_speed and np.linalg.norm(after - rest_position) < 5e-3, \
        f"on resume the arm went {1000 * np.linalg.norm(after - rest_position):.1f} mm at up to {peak:.2f} m/s"
    with pytest.raises(RobotError, match="paused by someone else"):
        robot.move_to(state.position, state.orientation)               # never re-armed by the driver itself
    robot.recover()                                                       # the operator's re-arm
    here = robot.state()
    assert wait(robot.move_to(here.position + [0.0, 0.02, 0.0], here.orientation)).status == "done"


@pytest.mark.parametrize("execution", ["stream", "waypoints"])
def test_a_stop_right_after_a_pause_sends_no_brake_and_re_arms_nothing(execution):
    """The tree fails on the interruption and halts, so stop() follows the pause within a tick: a brake
    streamed to the paused controller would be its latest target on resume, a waypoint stop would end
    in this driver's own set_state(0) (both seen before the fix)."""
    with emulated(execution=execution) as (emulator, robot):
        state = robot.state()
        motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
        wait_until(lambda: robot.state().position[0] > state.position[0] + 0.05, 10.0, "under way")
        stopped = []

        def halt_on_the_pause(report):   # after the driver's own report callback: as soon as it latched
            if report.get("state") == 3 and not stopped:
                stopped.append(robot.stop())
        robot._api.register_report_callback(halt_on_the_pause)
        emulator.inject("pause")
        # how soon is the fault matrix's bound (tests/drivers/test_xarm_faults.py); here what follows the stop
        wait_until(lambda: not motion.running and stopped, 5.0, "the motion ended and stopped")
        wait_until(lambda: not robot._busy(), 3.0, "the motion thread done")
        assert emulator.controller.state in (3, 4)                          # still paused, or its queue dropped
        # the simulated arm settles onto the pose the controller holds (it follows with a lag): rest is there
        wait_until(lambda: peak_speed(emulator, time.monotonic() - 0.1, commanded=False) < 1e-3, 3.0, "the arm at rest")
        _, rest_position, _ = emulator.arm.measured()
        t_resume = time.monotonic()
        emulator.inject("resume")
        time.sleep(1.0)
        _, after, _ = emulator.arm.measured()
        assert peak_speed(emulator, t_resume) < 0.02 and np.linalg.norm(after - rest_position) < 2e-3


def test_an_operator_stop_at_rest_is_never_re_armed_by_the_next_motion(arm):
    emulator, robot, other = arm
    other.set_state(4)
    state = _latched(robot, "stopped by someone else")
    assert emulator.controller.state == 4                                 # the driver did not undo the stop
    with pytest.raises(RobotError, match="stopped by someone else"):
        robot.gripper(400)
    robot.recover()
    assert wait(robot.move_to(state.position + [0.02, 0.0, 0.0], state.orientation)).status == "done"


@pytest.mark.parametrize("act, says", [(lambda other: other.set_state(4), "stopped by someone else (state 4"),
                                       (lambda other: other.set_mode(0), "reconfigured by someone else (state 5")],
                         ids=["operator stop", "mode change"])
def test_another_clients_stop_or_mode_change_mid_stream_is_named_not_a_controller_error(arm, act, says):
    emulator, robot, other = arm
    motion = _stream(robot)
    act(other)
    wait(motion, 1.0)
    assert motion.status == "interrupted" and says in motion.error, motion.error
    assert says in robot.state().error and emulator.controller.error_code == 0

def test_a_collision_is_a_controller_error_not_someone_elses_stop(arm):
    emulator, robot, _ = arm
    motion = _stream(robot)
    emulator.inject("collision")
    wait(motion, 2.0)
    assert motion.status == "error" and "C31" in motion.error, motion.error


def test_another_commanders_servo_targets_mid_stream_end_the_motion_and_stop_the_arm(arm):
    """Interleaved with the driver's 150 Hz stream, targets 5 mm off are steps the controller itself refuses
    (C60); either way the motion ends, not done, and the arm stops."""
    emulator, robot, other = arm
    motion = _stream(robot, 0.2)
    for _ in range(30):                                                   # 5 mm off, for 0.2 s
        _, pose = other.get_position(is_radian=False)
        other.set_servo_cartesian([pose[0], pose[1] + 5.0, *pose[2:]], is_radian=False)
        time.sleep(0.007)
        if not motion.running:
            break
    wait(motion, 1.0)
    assert motion.status in ("error", "interrupted") and ("C60" in motion.error or "another program" in motion.error)
    wait_until(lambda: emulator.controller.state == 4, 1.0, "the arm stopped")


def test_another_program_moving_the_arm_at_rest_is_noticed_and_refuses_the_next_motion(arm):
    emulator, robot, other = arm
    _, pose = other.get_position(is_radian=False)
    for k in range(1, 61):                                                # 10 mm in 0.4 s, smooth
        other.set_servo_cartesian([pose[0], pose[1] + 10.0 * k / 60, *pose[2:]], is_radian=False)
        time.sleep(0.0067)
    _latched(robot, "another program is commanding the xArm")


def test_a_pause_during_a_waypoint_motion_drops_the_queue_so_a_resume_moves_nothing():
    with emulated(execution="waypoints") as (emulator, robot):
        other = XArmAPI(robot.ip, is_radian=False, check_is_pause=False)
        try:
            state = robot.state()
            motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
            wait_until(lambda: robot.state().position[0] > state.position[0] + 0.04, 10.0, "under way")
            t_pause = time.monotonic()
            other.set_state(3)
            wait(motion, 1.0)
            assert motion.status == "interrupted" and "paused by someone else" in motion.error
            wait_until(lambda: emulator.rest_time(t_pause) is not None, 2.0, "the arm at rest")
            wait_until(lambda: len(emulator.controller.moves) == 0, 1.0, "the queue dropped")
            _, rest_position, _ = emulator.arm.measured()
            other.set_state(0)
            time.sleep(1.0)
            _, after, _ = emulator.arm.measured()
            assert np.linalg.norm(after - rest_position) < 2e-3
        finally:
            other.disconnect()


def test_a_gripper_command_during_a_pause_ends_at_once_and_the_next_one_works_after_recover(arm):
    """(The emulated fingers close in about 50 ms: held by a stuck gripper, the command is still running
    when the pause comes.)"""
    emulator, robot, other = arm
    emulator.inject("gripper-stuck")
    grip = robot.gripper(300)
    time.sleep(0.1)
    other.set_state(3)
    wait(grip, 1.0)
    assert grip.status == "interrupted" and "paused" in grip.error
    with pytest.raises(RobotError, match="paused"):
        robot.gripper(600)
    other.set_state(0)
    emulator.controller.gripper.stuck = False
    robot.recover()
    assert wait(robot.gripper(600), 4.0).status == "done"


TREE = """version: 1
name: there_and_back
root:
  Sequence:
    children:
      - MoveTo: {pose: {position: [0.55, 0.0, 0.30], orientation: [1.0, 0.0, 0.0, 0.0]}}
      - MoveTo: {pose: {position: [0.35, 0.0, 0.30], orientation: [1.0, 0.0, 0.0, 0.0]}}
"""


def test_with_an_operator_an_interrupted_tree_waits_says_why_and_goes_on_once_re_armed(arm, tmp_path):
    """`run --on-interrupt ask`: the paused motion's node asks the operator through the HRI channel and
    says so; confirmed, the arm is re-armed and the move goes on from where it stopped; the tree succeeds."""
    import threading

    from bt_runtime.core.clock import WallClock
    from bt_runtime.core.context import Context
    from bt_runtime.hri.channel import HriChannel
    from bt_runtime.run.runner import Runner
    from bt_runtime.tree.loader import load_tree
    from drivers.rearm import OperatorReArm

    emulator, robot, other = arm
    (tmp_path / "tree.yaml").write_text(TREE)
    clock = WallClock()
    hri = HriChannel(clock)
    context = Context(clock=clock, services={"robot": robot, "hri": hri, "rearm": OperatorReArm()})
    tree = load_tree(tmp_path / "tree.yaml", context=context)
    result = {}
    runner = threading.Thread(target=lambda: result.update(done=Runner(tree, rate=50.0, time_limit=60.0).run()))
    runner.start()
    try:
        wait_until(lambda: emulator.tcp_speed() > 0.1, 20.0, "the arm moving")
        t_pause = time.monotonic()
        other.set_state(3)
        wait_until(lambda: hri.pending(), 2.0, "a request to the operator")
        request = hri.pending()[0]
        move = next(n for n in tree.root.iterate() if n.status.name == "RUNNING" and n.node_type == "MoveTo")
        assert "waiting for the operator to re-arm the arm" in move.feedback_message
        assert request.id in move.feedback_message and "paused by someone else" in request.prompt
        time.sleep(0.5)
        assert emulator.rest_time(t_pause) is not None                   # held still while it waits
        other.set_state(0)                                                # the safeguard released...
        hri.answer(request.id, "confirm", by="operator")                  # ... and the operator confirms
        runner.join(60.0)
    finally:
        runner.join(1.0)
    assert result["done"].status.name == "SUCCESS", result
    assert peak_speed(emulator, t_pause) <= robot.limits.max_tcp_speed * STREAM_PEAK
    assert np.linalg.norm(robot.state().position - [0.35, 0.0, 0.30]) < 2e-3
