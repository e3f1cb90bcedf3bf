"""XArmRobot on the unmodified xarm-python-sdk, against the emulated controller over loopback.

Each test names the audit finding it guards where there is one (see docs/xarm.md)."""

import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from xarm.wrapper import XArmAPI
from xarm_emulated import emulated, emulator_on, next_host, servo_targets, spy_register, wait, wait_until

from bt_runtime.util.errors import UserError
from drivers import kinematics
from drivers.execution import TcpTrajectory, plan_move
from drivers.recorder import record_robot
from drivers.robot import Limits, RobotError, TrajectoryRefused
from drivers.xarm.arm_model import reduced_joint_speed
from drivers.xarm.errors import check, describe_error
from drivers.xarm.robot import XArmRobot
from drivers.xarm.units import from_sdk_pose, to_sdk_poses

pytestmark = pytest.mark.slow  # the real SDK against the emulated controller, in real time


@pytest.fixture
def arm():
    with emulated() as (emulator, robot):
        emulator.controller.record_servo = True
        yield emulator, robot


def test_connect_configures_the_controller_from_the_limits(arm):
    """Finding 1 (set_fence_mode returns a list), 12 (payload), 20 (reduced joint speed)."""
    emulator, robot = arm
    c = emulator.controller
    lim = robot.limits
    assert c.settings.tcp_offset == pytest.approx([0, 0, 172, 0, 0, 0])
    assert c.settings.boundary == [round(1000 * v) for v in (lim.workspace_max[0], lim.workspace_min[0],
                                                             lim.workspace_max[1], lim.workspace_min[1],
                                                             lim.workspace_max[2], lim.workspace_min[2])]
    assert c.settings.reduced_mode and c.settings.fence
    assert c.settings.reduced_speed > 1000 * lim.max_tcp_speed          # a margin over what is streamed
    assert c.settings.reduced_joint_speed == pytest.approx(reduced_joint_speed(lim))   # a margin, capped
    assert lim.max_joint_speed < c.settings.reduced_joint_speed <= np.pi + 1e-6   # float32 on the wire
    assert c.settings.tcp_load[0] > 0.5                                   # the gripper's mass is set
    assert c.mode == 1 and c.state == 2 and c.enabled
    assert c.gripper.enabled
    assert c.settings.self_collision and c.settings.collision_tool == 1   # the xArm Gripper in its model
    ranges = np.asarray(c.settings.reduced_joint_range).reshape(7, 2)[:6]
    assert np.allclose(ranges, np.asarray(lim.joint_limits), atol=1e-5)   # the controller's own joint check
    assert c.unknown_registers == set()
    state = robot.state()
    assert state.error is None and not state.moving


def test_no_resetting_setting_is_written_after_the_mode_is_started():
    """Audit 2, N2: the TCP offset, payload and collision sensitivity reset the controller (mode 0, state
    5; SDK#107), so they are written first and the mode is started and confirmed after them; a move right
    after connect then runs (it raised C60 from the flange's pose, the offset's reset landing later)."""
    writes = []
    with emulated(setup=lambda e: [spy_register(e, register, lambda payload, r=register: writes.append(r))
                                   for register in (12, 35, 36, 37)]) as (emulator, robot):
        starts = [i for i, r in enumerate(writes) if r == 12]
        assert {35, 36, 37} <= set(writes) and max(i for i, r in enumerate(writes) if r != 12) < starts[-1]
        assert emulator.controller.mode == 1 and emulator.controller.state == 2
        state = robot.state()
        motion = wait(robot.move_to(state.position + [0.0, 0.2, 0.0], state.orientation))
        assert motion.status == "done", motion.error


def test_the_box_is_judged_on_the_gripper_tcp_whatever_offset_the_controller_stored():
    """Audit 2, N6: with a stored offset of 0 the controller reports the flange: here inside the box while
    the gripper TCP is outside it (x max 0.70 m)."""
    host = next_host()
    q = np.array([-0.01, 0.56, -1.8, 0.78, 0.81, 0.0])
    assert kinematics.fk(q)[0][0] > Limits().workspace_max[0] > kinematics.flange(q)[0]
    with emulator_on(host) as emulator:
        emulator.place_arm(q)
        with pytest.raises(UserError, match="gripper TCP .* outside the workspace"):
            XArmRobot(host)


def test_with_a_stored_offset_of_zero_the_driver_reports_the_gripper_tcp(arm):
    """Audit 2, N6: the emulator powers on with the offset 0 (the flange); after connect the pose is the
    gripper's TCP, the forward kinematics of the joints."""
    _, robot = arm
    state = robot.sample()
    assert np.linalg.norm(state.position - kinematics.fk(state.joints)[0]) < 1e-3


@pytest.mark.parametrize("serial, refused", [("XF1305000001", True), ("XF1300000001", False)])
def test_joint_ranges_follow_the_arms_serial_number(serial, refused):
    """Audit 2, N8: serials 1305 up to below 8500 have the SDK's tighter XARM6_X4_1305 ranges (J2 up to
    116 deg): a move to J2 = 118 deg is refused before anything moves there, the older arm's is accepted."""
    start, goal_q = np.array([0, 2.0, -3.536, 0, -1.217, 0]), np.array([0, 2.06, -3.536, 0, -1.217, 0])
    with emulated(setup=lambda e: e.place_arm(start), emulator_options={"serial": serial}) as (emulator, robot):
        goal = kinematics.fk(goal_q)
        if refused:
            with pytest.raises(TrajectoryRefused, match="joint2 .* outside"):
                robot.move_to(*goal)
            assert emulator.controller.error_code == 0
        else:
            assert wait(robot.move_to(*goal)).status == "done"


def test_waypoint_execution_connects_in_position_mode():
    with emulated(execution="waypoints") as (emulator, _):
        assert emulator.controller.mode == 0 and emulator.controller.state == 2


def test_unreachable_arm_is_a_user_error_naming_the_ip():
    host = next_host()
    with pytest.raises(UserError, match=host.replace(".", r"\.")):
        XArmRobot(host)


def test_an_arm_outside_the_workspace_is_refused_before_the_fence_is_enabled():
    """Finding 19."""
    outside = kinematics.HOME.copy()
    outside[0] = np.pi                                                    # TCP behind the base, x < 0
    host = next_host()
    with emulator_on(host) as emulator:
        emulator.place_arm(outside)
        with pytest.raises(UserError, match="outside the workspace"):
            XArmRobot(host)
        assert not emulator.controller.settings.fence and not emulator.controller.enabled


def test_an_arm_in_error_at_connect_is_left_alone_and_recover_enables_it():
    """Findings 5 (connect read cached defaults) and 4 (recover read a cached error)."""
    with emulated(setup=lambda e: e.inject("collision")) as (emulator, robot):
        assert robot.state().error_code == 31 and "C31" in robot.state().error
        assert not emulator.controller.ready
        with pytest.raises(RobotError, match="C31"):
            robot.move_to(robot.state().position, robot.state().orientation)
        robot.recover()
        assert robot.state().error is None and emulator.controller.ready and emulator.controller.mode == 1


def test_streamed_motion_reaches_the_goal_in_steps_no_larger_than_planned(arm):
    emulator, robot = arm
    state = robot.state()
    goal = state.position + [0.06, -0.04, 0.03]
    wait(robot.move_to(goal, state.orientation))
    wait_until(lambda: not robot.state().moving)
    assert np.linalg.norm(robot.state().position - goal) < 2e-3
    _, targets = servo_targets(emulator)
    steps = np.linalg.norm(np.diff(targets, axis=0), axis=1)
    assert steps.max() <= 1000 * robot.limits.max_tcp_speed * robot.dt * 1.06
    assert targets[-1] == pytest.approx(1000 * goal, abs=0.01)


def test_back_to_back_motions_start_where_the_last_one_was_commanded(arm):
    """Finding 2: the first servo step of a motion must not jump (it did by up to 10 mm on 5 Hz reports)."""
    emulator, robot = arm
    start = robot.state()
    planned = 1000 * robot.limits.max_tcp_speed * robot.dt * 1.06
    for k in range(4):
        offset = [0.05, 0.0, 0.0] if k % 2 == 0 else [0.0, 0.0, 0.0]
        motion = wait(robot.move_to(start.position + offset, start.orientation))
        assert motion.status == "done", motion.error
    _, targets = servo_targets(emulator)
    steps = np.linalg.norm(np.diff(targets, axis=0), axis=1)
    assert steps.max() <= planned, f"largest servo step {steps.max():.2f} mm, planned {planned:.2f} mm"
    assert emulator.controller.error_code == 0


def test_a_trajectory_that_does_not_start_at_the_arm_is_refused(arm):
    emulator, robot = arm
    state = robot.state()
    t = np.linspace(0.0, 1.0, 101)
    away = state.position + [0.01, 0.0, 0.0]
    path = TcpTrajectory(t, away + t[:, None] * [0.02, 0.0, 0.0], np.tile(state.orientation, (101, 1)))
    with pytest.raises(TrajectoryRefused, match="mm"):
        robot.execute(path)
    assert emulator.controller.servo_commands == []


@pytest.mark.parametrize("execution", ["stream", "waypoints"])
def test_refused_trajectories_send_no_motion_command(execution):
    with emulated(execution=execution) as (emulator, robot):
        emulator.controller.record_servo = True
        state = robot.state()
        outside = state.position.copy()
        outside[2] = robot.limits.workspace_max[2] + 0.05
        with pytest.raises(TrajectoryRefused):
            robot.move_to(outside, state.orientation)
        into_the_table = state.position.copy()
        into_the_table[2] = 0.005          # inside the box (z >= 0), but the finger pads reach 13 mm below the TCP
        with pytest.raises(TrajectoryRefused, match="the arm reaches the table: table and .*pad"):
            robot.move_to(into_the_table, state.orientation)
        assert emulator.controller.servo_commands == [] and len(emulator.controller.moves) == 0


def test_stream_stop_decelerates_within_the_limits(arm):
    emulator, robot = arm
    state = robot.state()
    motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
    wait_until(lambda: motion.progress > 0.45)
    robot.stop()
    assert motion.status == "stopped"
    wait_until(lambda: not robot.state().moving, 3.0, "rest")
    times, targets = servo_targets(emulator)
    x = targets[:, 0] / 1000.0
    v = np.diff(x) / robot.dt
    assert v.max() > 0.25                                                # it was cruising
    assert np.abs(np.diff(v)).max() / robot.dt <= robot.limits.max_tcp_acc * 1.06
    assert x[-1] < state.position[0] + 0.19                              # stopped short of the goal
    assert emulator.controller.error_code == 0


def test_waypoint_motion_keeps_the_cache_small_and_reaches_the_goal():
    with emulated(execution="waypoints", max_queued=4) as (emulator, robot):
        seen = []
        spy_register(emulator, 21, lambda payload: seen.append(len(emulator.controller.moves)))
        start = robot.state()
        t = np.linspace(0.0, 2.0, 201)
        goal = start.position + [0.1, 0.05, 0.0]
        path = TcpTrajectory(t, start.position + (t / 2.0)[:, None] * (goal - start.position), np.tile(start.orientation, (201, 1)))
        motion = wait(robot.execute(path), 20.0)
        assert motion.status == "done", motion.error
        wait_until(lambda: not robot.state().moving)
        assert np.linalg.norm(robot.state().position - goal) < 2e-3
        assert len(seen) > 10 and max(seen) < 4


def test_waypoint_stop_pauses_then_drops_the_queue():
    with emulated(execution="waypoints") as (emulator, robot):
        start = robot.state()
        t = np.linspace(0.0, 2.0, 201)
        path = TcpTrajectory(t, start.position + (t / 2.0)[:, None] * [0.15, 0.0, 0.0], np.tile(start.orientation, (201, 1)))
        motion = robot.execute(path)
        wait_until(lambda: robot.state().position[0] > start.position[0] + 0.04, 10.0, "halfway")
        t0 = time.monotonic()
        robot.stop()
        wait_until(lambda: emulator.rest_time(t0) is not None, 2.0, "rest")
        assert motion.status == "stopped"
        wait_until(lambda: len(emulator.controller.moves) == 0 and emulator.controller.state == 2, 3.0, "flushed")
        assert robot.state().position[0] < start.position[0] + 0.14


def test_a_collision_ends_the_motion_and_recover_clears_it(arm):
    """Finding 4: recover() must read the controller's error afresh."""
    emulator, robot = arm
    state = robot.state()
    motion = robot.move_to(state.position + [0.15, 0.0, 0.0], state.orientation)
    wait_until(lambda: motion.progress > 0.3)
    emulator.inject("collision")
    wait(motion, 2.0)
    assert motion.status == "error" and "C31" in motion.error
    wait_until(lambda: robot.state().error_code == 31, 1.0, "the error reported")
    robot.recover()
    assert robot.state().error is None
    here = robot.state()
    assert wait(robot.move_to(here.position + [0.0, 0.02, 0.0], here.orientation)).status == "done"


def test_a_controller_error_while_streaming_is_seen_within_a_servo_period(arm):
    emulator, robot = arm
    state = robot.state()
    motion = robot.move_to(state.position + [0.15, 0.0, 0.0], state.orientation)
    wait_until(lambda: motion.progress > 0.3)
    t0 = time.monotonic()
    emulator.inject("servo-speed")
    wait(motion, 1.0)
    assert motion.status == "error" and "C60" in motion.error
    assert time.monotonic() - t0 < 0.2


def test_a_gripper_fault_ends_the_gripper_motion_with_an_error(arm):
    """Finding 7: a bare 102 from get_gripper_position crashed the watcher and the motion never ended."""
    emulator, robot = arm
    emulator.inject("gripper")
    motion = robot.gripper(100)
    wait(motion, 3.0)
    assert motion.status == "error" and "102" in motion.error and "gripper" in motion.error.lower()
    assert not robot.state().moving


def test_gripper_does_not_wait_for_the_arm_and_stops_on_a_grasp(arm):
    emulator, robot = arm
    state = robot.state()
    moving = robot.move_to(state.position + [0.1, 0.0, 0.0], state.orientation)
    t0 = time.monotonic()
    grip = robot.gripper(300)
    assert time.monotonic() - t0 < 0.2 and moving.running       # returned at once while the arm moves
    wait(grip, 4.0)
    assert grip.status == "done" and abs(robot.state().gripper - 300) < 25
    wait(moving)


def test_a_trajectory_gripper_column_is_followed_without_delaying_the_servo_stream(arm):
    """Finding 9: gripper I/O (RS-485 round trips through the controller) stays out of the servo thread."""
    emulator, robot = arm
    emulator.controller.modbus_latency = 0.004
    threads = []
    send = robot._api.set_gripper_position

    def spy(*args, **kwargs):
        threads.append(threading.current_thread().name)
        return send(*args, **kwargs)
    robot._api.set_gripper_position = spy
    state = robot.state()
    start, goal = state.position, state.position + [0.1, 0.0, 0.0]
    there = plan_move((start, state.orientation), (goal, state.orientation), robot.limits, dt=0.01)
    wait(robot.execute(there))   # the baseline: the same stream without a gripper column
    plain = np.diff(servo_targets(emulator)[0])
    back = plan_move((goal, state.orientation), (start, state.orientation), robot.limits, dt=0.01)
    back.gripper = np.linspace(850.0, 100.0, len(back.t))
    wait(robot.execute(back))
    wait_until(lambda: abs(robot.state().gripper - 100) < 30, 3.0, "gripper closed")
    assert len(threads) > 5 and set(threads) == {"xarm-gripper"}
    gripped = np.diff(servo_targets(emulator)[0][len(plain) + 1:])
    # in the servo thread each gripper command would cost two round trips (8 ms) on top of the period; the
    # baseline in the same run, not a fixed bound, as a loaded machine stretches both streams alike
    assert np.percentile(gripped, 99) < np.percentile(plain, 99) + emulator.controller.modbus_latency, \
        f"p99 servo interval {1000 * np.percentile(gripped, 99):.1f} ms, without the gripper {1000 * np.percentile(plain, 99):.1f} ms"


def test_execute_while_moving_is_refused_and_close_stops_the_arm():
    with emulated() as (emulator, robot):
        state = robot.state()
        robot.move_to(state.position + [0.15, 0.0, 0.0], state.orientation)
        time.sleep(0.1)
        with pytest.raises(RobotError, match="moving"):
            robot.move_to(state.position, state.orientation)
        t0 = time.monotonic()
        robot.close()
        wait_until(lambda: emulator.rest_time(t0) is not None, 1.0, "the arm at rest")
        assert emulator.rest_time(t0) - t0 < 0.5


def test_a_failing_waypoint_worker_stops_the_arm():
    """Finding 8: queued set_position moves kept the arm moving after the worker failed."""
    with emulated(execution="waypoints", max_queued=8) as (emulator, robot):
        start = robot.state()
        t = np.linspace(0.0, 2.0, 201)
        path = TcpTrajectory(t, start.position + (t / 2.0)[:, None] * [0.15, 0.0, 0.0], np.tile(start.orientation, (201, 1)))
        sent = []
        real = robot._api.set_position

        def failing(*args, **kwargs):
            sent.append(1)
            if len(sent) > 6:
                raise OSError("simulated failure inside the motion worker")
            return real(*args, **kwargs)
        robot._api.set_position = failing
        motion = robot.execute(path)
        wait(motion, 5.0)
        t_fail = time.monotonic()
        assert motion.status == "error"
        wait_until(lambda: emulator.rest_time(t_fail) is not None, 1.0, "the arm at rest")
        assert len(emulator.controller.moves) == 0
        assert not robot.state().moving


EXIT_WITHOUT_CLOSE = """
import sys, time
import numpy as np
from drivers.execution import TcpTrajectory
from drivers.xarm.robot import XArmRobot
robot = XArmRobot(sys.argv[1], execution="waypoints")
s = robot.state()
t = np.linspace(0.0, 3.0, 301)
robot.execute(TcpTrajectory(t, s.position + (t / 3.0)[:, None] * [0.15, 0.0, 0.0], np.tile(s.orientation, (301, 1))))
time.sleep(0.5)
print("exiting", flush=True)
sys.exit(0)   # no close(): the driver must stop the arm on its way out
"""


def test_a_process_that_exits_without_closing_stops_the_arm():
    """Finding 8: on the real controller the queued moves outlive the client."""
    host = next_host()
    with emulator_on(host) as emulator:
        done = subprocess.run([sys.executable, "-c", EXIT_WITHOUT_CLOSE, host], capture_output=True, text=True,
                              timeout=60)
        t_exit = time.monotonic()
        assert "exiting" in done.stdout, done.stderr
        wait_until(lambda: emulator.rest_time(t_exit - 0.5) is not None, 2.0, "the arm at rest")
        assert len(emulator.controller.moves) == 0


def test_free_drive_records_every_sample_fresh(arm, tmp_path):
    """Finding 3: samples were stair-stepped at the 5 Hz report rate."""
    emulator, robot = arm
    start = robot.state().joints
    stop = threading.Event()

    def person():
        t0 = time.monotonic()
        while not stop.is_set():
            s = min((time.monotonic() - t0) / 1.5, 1.0)
            q = start.copy()
            q[0] += 0.3 * s
            try:
                emulator.controller.guide(q)
            except RuntimeError:
                pass   # not in teaching mode yet
            time.sleep(0.005)
    guide = threading.Thread(target=person, daemon=True)
    guide.start()
    t_end = time.monotonic() + 1.6
    out = record_robot(robot, tmp_path / "demo.csv", rate=50.0, stop=lambda: time.monotonic() > t_end,
                       log=lambda *_: None)   # the emulated arm is measured at 100 Hz, so 50 Hz sees each change
    stop.set()
    guide.join()
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert len(rows) > 60
    moving = rows[(rows[:, 0] > 0.2) & (rows[:, 0] < 1.3)]
    distinct = np.mean(np.abs(np.diff(moving[:, 2])) > 1e-5)
    assert distinct > 0.95, f"only {distinct:.0%} of consecutive samples differ"
    assert np.median(np.diff(rows[:, 0])) == pytest.approx(0.02, abs=0.003)   # the times samples were read
    assert emulator.controller.mode == 1                                   # back to servo mode afterwards


def test_free_drive_enters_teaching_mode_through_mode_0():
    """Finding 11: set_mode(2) from a non-zero mode may end in mode 0 on some firmware."""
    with emulated() as (emulator, robot):
        modes = []
        spy_register(emulator, 19, lambda payload: modes.append(payload[0]))
        robot.free_drive(True)
        assert emulator.controller.mode == 2 and modes[-2:] == [0, 2]
        robot.free_drive(False)
        assert emulator.controller.mode == 1


def test_a_driver_closed_in_free_drive_leaves_the_controller_in_servo_mode_holding():
    """A process that ends while a person guides the arm (an interrupt) does not leave it in teaching mode."""
    with emulated() as (emulator, robot):
        robot.free_drive(True)
        assert emulator.controller.mode == 2
        robot.close()
        assert emulator.controller.mode == 1


def test_unit_conversion_round_trip():
    p = np.array([[0.3, -0.1, 0.25]])
    q = np.array([[1.0, 0.0, 0.0, 0.0]])
    sdk = to_sdk_poses(p, q)
    assert sdk[0, :3] == pytest.approx([300.0, -100.0, 250.0])
    back_p, back_q = from_sdk_pose(sdk[0])
    assert back_p == pytest.approx(p[0])
    assert abs(abs(np.dot(back_q, q[0])) - 1) < 1e-9


def test_error_messages_name_the_call_code_and_meaning():
    with pytest.raises(RobotError, match=r"set_state\(0\) refused: xArm controller error C31"):
        check(1, "set_state(0)", error_code=31)
    with pytest.raises(RobotError, match="102.*gripper"):
        check(102, "set_gripper_position")
    with pytest.raises(RobotError, match="code 77: unknown"):
        check(77, "x")
    check([0], "set_fence_mode")                                        # the SDK returns a list there
    assert "linear speed" in describe_error(60)
    assert describe_error(18).startswith("C18")


def test_limits_are_frozen_defaults():
    assert Limits().max_tcp_speed == 0.30



LINK_FAULTS = ("close-command", "restart")   # the link to the controller goes: an interruption, not an error


@pytest.mark.parametrize("fault, reported", [("collision", "C31"), ("servo-speed", "C60"),
                                             ("close-command", "connection"), ("restart", "xArm at")])
def test_a_fault_mid_stream_ends_the_motion_and_the_arm_rests(fault, reported):
    """Each fault in the middle of a streamed motion: the motion ends with the cause, the arm is at rest
    within 0.5 s of the fault (docs/xarm.md lists the measured times)."""
    with emulated() as (emulator, robot):
        state = robot.state()
        motion = robot.move_to(state.position + [0.15, 0.0, 0.0], state.orientation)
        wait_until(lambda: motion.progress > 0.4, 5.0, "cruising")
        t_fault = time.monotonic()
        emulator.inject(fault)
        wait(motion, 2.0)
        assert motion.status == ("interrupted" if fault in LINK_FAULTS else "error") and reported in motion.error, \
            motion.error
        wait_until(lambda: emulator.rest_time(t_fault) is not None, 1.0, "the arm at rest")
        assert emulator.rest_time(t_fault) - t_fault < 0.5


def test_dropped_reports_are_a_lost_link_that_refuses_motions_until_recover():
    with emulated() as (emulator, robot):
        emulator.inject("drop-reports")
        wait_until(lambda: "no report from the xArm" in (robot.state().error or ""), 5.0, "the lost link latched")
        state = robot.state()
        with pytest.raises(RobotError, match="no report from the xArm"):
            robot.move_to(state.position + [0.02, 0.0, 0.0], state.orientation)
        wait_until(lambda: time.monotonic() - robot._report_time < 0.05, 5.0, "reports again")
        with pytest.raises(RobotError, match="no report from the xArm"):   # reports again: still latched
            robot.move_to(state.position + [0.02, 0.0, 0.0], state.orientation)
        robot.recover()
        assert wait(robot.move_to(state.position + [0.02, 0.0, 0.0], state.orientation)).status == "done"


def test_fingers_that_never_move_are_a_failed_grasp_not_done(arm):
    """Audit 2, N5: a stuck gripper was "done" after 0.37 s with progress 1.0."""
    emulator, robot = arm
    emulator.inject("gripper-stuck")
    t0 = time.monotonic()
    motion = wait(robot.gripper(300), 3.0)
    assert motion.status == "error" and "did not move" in motion.error and motion.progress < 0.1
    assert time.monotonic() - t0 < 1.5


def test_a_gripper_disabled_by_someone_else_is_enabled_again_and_arrives(arm):
    emulator, robot = arm
    other = XArmAPI(robot.ip, is_radian=False, check_is_pause=False)
    try:
        other.set_gripper_enable(False)
    finally:
        other.disconnect()
    motion = wait(robot.gripper(300), 3.0)
    assert motion.status == "done" and abs(robot.state().gripper - 300) < 10


def test_fingers_stopped_short_after_moving_are_a_grasp(arm):
    """An object between the fingers: they move, then stall short of the target (stuck here on the way)."""
    emulator, robot = arm
    start = robot.state().gripper
    motion = robot.gripper(100)
    wait_until(lambda: emulator.arm.gripper_position() < start - 100, 2.0, "the fingers moving")
    emulator.inject("gripper-stuck")
    wait(motion, 3.0)
    assert motion.status == "done" and 0.1 < motion.progress < 0.99


def test_a_pulled_cable_ends_the_motion_within_half_a_second_and_stays_latched(arm):
    """Audit 2, N7: the motion ended after 6.0 s, `state()` said moving with no error for 40 s."""
    emulator, robot = arm
    state = robot.state()
    motion = robot.move_to(state.position + [0.15, 0.0, 0.0], state.orientation)
    wait_until(lambda: motion.progress > 0.3, 5.0, "under way")
    t0 = time.monotonic()
    emulator.inject("pull-cable")
    wait(motion, 1.0)
    assert time.monotonic() - t0 < 0.5
    assert motion.status == "interrupted" and "no report from the xArm" in motion.error
    assert "no report from the xArm" in robot.state().error
    emulator.inject("plug-cable")
    wait_until(lambda: time.monotonic() - robot._report_time < 0.05, 5.0, "reports again")
    with pytest.raises(RobotError, match="no report from the xArm"):
        robot.move_to(state.position, state.orientation)
    robot.recover()
    assert wait(robot.move_to(state.position, state.orientation)).status == "done"


def test_servo_commands_arrive_at_least_a_receive_cycle_apart(arm):
    """Audit 2, N11: two commands in one 4 ms controller cycle corrupt its estimates (xarm_ros2#89); the
    driver keeps them 0.8 periods apart even when its thread runs late."""
    emulator, robot = arm
    state = robot.state()
    wait(robot.move_to(state.position + [0.1, 0.05, 0.0], state.orientation))
    times, _ = servo_targets(emulator)
    assert len(times) > 50 and np.diff(times).min() >= 0.004 and emulator.controller.servo_violations == []


def test_a_controller_answering_garbage_is_refused_within_the_connect_deadline():
    """Something on the xArm's ports that answers random bytes: the SDK's connect retried for good (the
    run hung); now one message naming the address, within CONNECT_TIMEOUT_S."""
    import os
    import socket

    from drivers.xarm.robot import CONNECT_TIMEOUT_S

    host, stop = next_host(), threading.Event()

    def serve(server: socket.socket, answers: bool) -> None:
        with server:
            server.settimeout(0.2)
            while not stop.is_set():
                try:
                    client, _ = server.accept()
                except TimeoutError:
                    continue
                threading.Thread(target=talk, args=(client, answers), daemon=True).start()

    def talk(client: socket.socket, answers: bool) -> None:
        with client:
            try:
                while not stop.is_set():
                    if answers:
                        if not client.recv(4096):
                            return
                    else:
                        time.sleep(0.01)
                    client.sendall(os.urandom(64))
            except OSError:
                return
    for port, answers in ((502, True), (30001, False), (30002, False), (30003, False)):   # listening before the driver
        threading.Thread(target=serve, args=(socket.create_server((host, port)), answers), daemon=True).start()
    t0 = time.monotonic()
    try:
        with pytest.raises(UserError, match=rf"{host.replace('.', '[.]')}: something answers there"):
            XArmRobot(host)
    finally:
        stop.set()
    assert time.monotonic() - t0 < CONNECT_TIMEOUT_S + 3
