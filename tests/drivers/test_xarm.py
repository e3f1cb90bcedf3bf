"""The real-arm driver against the fake XArmAPI (which enforces the SDK's contract), and the fake itself."""

import sys
import time

import numpy as np
import pytest

from bt_runtime.errors import UserError
from drivers import kinematics
from drivers.execution import Path, plan_move
from drivers.fake_xarm import FakeXArmAPI
from drivers.robot import Limits, RobotError, TrajectoryRefused
from drivers.xarm import XArmRobot, from_sdk_pose, to_sdk_poses
from drivers.xarm_errors import check, describe_error

IP = "192.0.2.10"


def connect(execution="stream", limits=None, **fake_options):
    made = []

    def factory(ip):
        made.append(FakeXArmAPI(ip, **fake_options))
        return made[-1]

    return XArmRobot(IP, limits or Limits(), api_factory=factory, execution=execution), made[0]


@pytest.fixture
def arm():
    robot, fake = connect()
    yield robot, fake
    robot.close()


def wait(motion, timeout=5.0):
    deadline = time.monotonic() + timeout
    while motion.running:
        assert time.monotonic() < deadline, f"motion still running after {timeout} s: {motion}"
        time.sleep(0.01)
    return motion


def calls(fake, name):
    return [args for call, args in fake.calls if call == name]


def test_connect_sets_the_safety_boundary_tcp_offset_and_servo_mode(arm):
    robot, fake = arm
    lim = robot.limits
    assert fake.boundary == [1000 * lim.workspace_max[0], 1000 * lim.workspace_min[0],
                             1000 * lim.workspace_max[1], 1000 * lim.workspace_min[1],
                             1000 * lim.workspace_max[2], 1000 * lim.workspace_min[2]]
    assert calls(fake, "set_reduced_max_tcp_speed") == [{"speed": 1000 * lim.max_tcp_speed}]
    assert fake.tcp_offset == pytest.approx([0, 0, 172.0, 0, 0, 0])
    assert (fake.mode, fake.state) == (1, 2)
    state = robot.state()
    p, q = kinematics.fk(fake.joints_rad)
    assert np.allclose(state.position, p, atol=1e-4)          # the controller's TCP is the gripper's
    assert abs(abs(np.dot(state.orientation, q)) - 1) < 1e-6
    assert state.gripper == 850.0 and state.error is None and fake.violations == []


def test_waypoint_execution_connects_in_position_mode():
    robot, fake = connect("waypoints")
    try:
        assert (fake.mode, fake.state) == (0, 2)
    finally:
        robot.close()


def test_missing_sdk_is_a_user_error_naming_the_ip(monkeypatch):
    monkeypatch.setitem(sys.modules, "xarm", None)
    monkeypatch.setitem(sys.modules, "xarm.wrapper", None)
    with pytest.raises(UserError, match=r"192\.0\.2\.10.*xarm-python-sdk"):
        XArmRobot(IP)


def test_unreachable_arm_is_a_user_error_naming_the_ip():
    with pytest.raises(UserError, match=r"cannot connect to the xArm at 192\.0\.2\.10"):
        XArmRobot(IP, api_factory=lambda ip: FakeXArmAPI(ip, reachable=False))
    with pytest.raises(UserError, match=r"192\.0\.2\.10: no answer"):
        XArmRobot(IP, api_factory=lambda ip: FakeXArmAPI(ip, do_not_open=True))


def test_streamed_motion_reaches_the_goal_in_small_mm_degree_steps(arm):
    robot, fake = arm
    state = robot.state()
    goal = state.position + [0.06, -0.04, 0.03]
    motion = robot.move_to(goal, state.orientation)
    assert motion.running
    wait(motion)
    assert motion.status == "done" and motion.progress == 1.0
    assert np.linalg.norm(fake.pose_m[0] - goal) < 1e-3
    assert np.linalg.norm(robot.state().position - goal) < 1e-3
    poses = np.array([c["mvpose"] for c in calls(fake, "set_servo_cartesian")])
    assert all(c["is_radian"] is False for c in calls(fake, "set_servo_cartesian"))
    assert poses[-1][:3] == pytest.approx(1000 * goal, abs=0.01)        # millimetres
    assert np.allclose(np.abs(poses[:, 3]), 180.0, atol=1e-6)             # degrees: pointing down
    steps = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    assert steps.max() <= 1000 * robot.limits.max_tcp_speed * robot.dt * 1.06
    assert len(poses) == pytest.approx(motion.duration / robot.dt, abs=3)
    assert fake.violations == []


def test_waypoint_motion_never_overfills_the_command_cache():
    robot, fake = connect("waypoints", cache_limit=8)
    robot.max_queued = 4
    try:
        start = robot.state()
        t = np.linspace(0.0, 1.2, 121)
        s = 0.5 - 0.5 * np.cos(np.pi * t / 1.2)          # smooth rest to rest, 0.1 m, about 0.13 m/s peak
        path = Path(t, start.position + s[:, None] * [0.1, 0.0, 0.0], np.tile(start.orientation, (len(t), 1)))
        motion = wait(robot.execute(path), timeout=10)
        assert motion.status == "done", motion.error
        assert len(calls(fake, "set_position")) >= 15         # more than the cache holds
        assert fake.warn_code == 0 and fake.violations == []
        assert np.linalg.norm(fake.pose_m[0] - path.position[-1]) < 1e-3
        assert all(c["is_radian"] is False and c["wait"] is False for c in calls(fake, "set_position"))
    finally:
        robot.close()


@pytest.mark.parametrize("execution", ["stream", "waypoints"])
def test_refused_trajectories_send_no_motion_command(execution):
    robot, fake = connect(execution)
    try:
        state = robot.state()
        outside = state.position.copy()
        outside[0] = robot.limits.workspace_max[0] + 0.05
        with pytest.raises(TrajectoryRefused, match="outside the workspace"):
            robot.move_to(outside, state.orientation)
        t = np.linspace(0.0, 0.1, 11)
        fast = Path(t, state.position + (t / 0.1)[:, None] * [0.1, 0, 0], np.tile(state.orientation, (11, 1)))
        with pytest.raises(TrajectoryRefused, match="TCP speed"):
            robot.execute(fast)
        away = Path(t, np.tile(state.position + [0.03, 0, 0], (11, 1)), np.tile(state.orientation, (11, 1)))
        with pytest.raises(TrajectoryRefused, match="move_to its first pose"):
            robot.execute(away)
        with pytest.raises(TrajectoryRefused, match="gripper position"):
            robot.gripper(900)
        sent = [c for c, _ in fake.calls if c in ("set_servo_cartesian", "set_position", "set_gripper_position")]
        assert sent == []
        assert np.allclose(fake.pose_m[0], state.position, atol=1e-6)
    finally:
        robot.close()


def test_stream_stop_decelerates_within_the_limits(arm):
    robot, fake = arm
    state = robot.state()
    motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
    while motion.progress < 0.45:
        time.sleep(0.005)
    robot.stop()
    n = len(calls(fake, "set_servo_cartesian"))             # commands sent before the stop (give or take one)
    assert motion.status == "stopped"
    deadline = time.monotonic() + 2.0
    while robot.state().moving:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    x = np.array([c["mvpose"][0] for c in calls(fake, "set_servo_cartesian")]) / 1000.0
    v = np.diff(x) / robot.dt
    a = np.diff(v) / robot.dt
    v_stop = v[n - 2]
    assert v_stop > 0.25                                     # it was cruising
    assert np.all(v[n - 2:] >= -1e-9)                        # decelerates, never reverses
    assert np.all(np.diff(v[n - 2:]) <= 1e-9)                # monotonically
    assert np.abs(a).max() <= robot.limits.max_tcp_acc * 1.06
    braking = x[-1] - x[n - 1]
    assert braking > 0.9 * v_stop ** 2 / (2 * robot.limits.max_tcp_acc)   # not a jump
    assert x[-1] < state.position[0] + 0.2 - 0.01            # stopped short of the goal
    assert fake.violations == []


def test_waypoint_stop_pauses_then_drops_the_queue():
    robot, fake = connect("waypoints")
    try:
        state = robot.state()
        motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
        time.sleep(0.5)
        robot.stop()
        assert motion.status == "stopped"
        deadline = time.monotonic() + 3.0
        while robot.state().moving:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        states = [c["state"] for c in calls(fake, "set_state")]
        assert states[-3:] == [3, 4, 0]
        assert fake.violations == []                          # set_state(4) came at rest: no abrupt stop
        assert fake.cmd_num == 0 and fake.state == 2
        stopped_at = fake.pose_m[0][0]
        assert state.position[0] + 0.02 < stopped_at < state.position[0] + 0.19
        again = robot.move_to(state.position, state.orientation)
        assert wait(again).status == "done"
    finally:
        robot.close()


def test_controller_error_ends_the_motion_and_recover_clears_it(arm):
    robot, fake = arm
    state = robot.state()
    motion = robot.move_to(state.position + [0.15, 0.0, 0.0], state.orientation)
    time.sleep(0.2)
    fake.inject_error(31)
    wait(motion)
    assert motion.status == "error"
    assert "C31" in motion.error and "collision" in motion.error
    time.sleep(0.05)
    assert robot.state().error_code == 31 and "C31" in robot.state().error
    with pytest.raises(RobotError, match="recover") as refused:
        robot.move_to(state.position, state.orientation)
    assert refused.value.code == 31
    robot.recover()
    order = [c for c, _ in fake.calls if c in ("clean_error", "motion_enable", "set_mode", "set_state")][-4:]
    assert order == ["clean_error", "motion_enable", "set_mode", "set_state"]
    assert robot.state().error is None and (fake.mode, fake.state) == (1, 2)
    current = robot.state()
    assert wait(robot.move_to(state.position, current.orientation)).status == "done"


def test_gripper_does_not_wait_for_the_arm_and_stops_on_a_grasp():
    robot, fake = connect(grasp_at=300.0)
    try:
        state = robot.state()
        motion = robot.move_to(state.position + [0.1, 0.0, 0.0], state.orientation)
        time.sleep(0.1)
        grip = robot.gripper(0)
        assert motion.running                                 # the arm kept moving
        assert calls(fake, "set_gripper_position")[-1]["wait_motion"] is False
        wait(grip)
        assert grip.status == "done" and abs(robot.state().gripper - 300.0) < 2   # held by the object
        wait(motion)
        assert motion.status == "done" and fake.violations == []
    finally:
        robot.close()


def test_a_trajectory_gripper_column_is_followed():
    robot, fake = connect()
    try:
        state = robot.state()
        path = plan_move((state.position, state.orientation), (state.position + [0.05, 0, 0], state.orientation),
                         robot.limits, dt=robot.dt)
        path.gripper = np.linspace(850.0, 0.0, len(path.t))
        wait(robot.execute(path))
        sent = [c["pos"] for c in calls(fake, "set_gripper_position")]
        assert len(sent) >= 5 and sent[-1] == 0.0
        assert all(c["wait_motion"] is False for c in calls(fake, "set_gripper_position"))
        assert fake.violations == []
    finally:
        robot.close()


def test_execute_while_moving_is_refused_and_close_stops_the_arm():
    robot, fake = connect()
    state = robot.state()
    motion = robot.move_to(state.position + [0.2, 0.0, 0.0], state.orientation)
    time.sleep(0.2)
    with pytest.raises(RobotError, match="moving"):
        robot.move_to(state.position, state.orientation)
    robot.close()
    assert motion.status == "stopped" and not fake.connected and fake.violations == []
    assert ("release_report_callback" in [c for c, _ in fake.calls]) or fake._callbacks["report"] == []
    assert fake.pose_m[0][0] < state.position[0] + 0.19


def test_unit_conversion_round_trip():
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.5, 0.5, (5, 3))
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    sdk = to_sdk_poses(p, q)
    for i in range(5):
        p2, q2 = from_sdk_pose(sdk[i])
        assert np.allclose(p2, p[i]) and abs(abs(np.dot(q2, q[i])) - 1) < 1e-9
        p3, q3 = from_sdk_pose([*sdk[i][:3], *np.radians(sdk[i][3:])], is_radian=True)
        assert np.allclose(p3, p[i]) and abs(abs(np.dot(q3, q[i])) - 1) < 1e-9


def test_error_messages_name_the_call_code_and_meaning():
    assert describe_error(35).startswith("C35: safety boundary")
    with pytest.raises(RobotError, match=r"set_position refused: xArm controller error C22: self-collision") as e:
        check(1, "set_position", error_code=22)
    assert e.value.code == 22
    with pytest.raises(RobotError, match=r"W11: command cache full"):
        check(2, "set_position", warn_code=11)
    with pytest.raises(RobotError, match=r"SDK code -2: the arm is not ready"):
        check(-2, "set_servo_cartesian")
    check(0, "anything")


# -- the fake's own contract -----------------------------------------------------------------------------

def ready(fake, mode):
    assert fake.motion_enable(True) == 0
    assert fake.set_mode(mode) == 0
    assert fake.set_state(0) == 0


def test_fake_needs_enable_and_set_state_and_applies_modes_at_set_state():
    fake = FakeXArmAPI(IP, realtime=False)
    pose = fake.position
    assert fake.set_position(*pose) == -2                       # motion not enabled
    fake.motion_enable(True)
    assert fake.set_position(*pose) == 9                        # state not set
    fake.set_mode(1)
    assert fake.mode == 0                                       # not yet
    fake.set_state(0)
    assert fake.mode == 1
    assert fake.set_position(*pose) == 9                        # wrong mode for set_position
    assert fake.set_servo_cartesian(pose) == 0
    fake.disconnect()
    assert fake.set_servo_cartesian(pose) == -1


def test_fake_raises_c60_for_a_large_servo_step_and_c35_outside_the_boundary():
    fake = FakeXArmAPI(IP, realtime=False)
    ready(fake, 1)
    pose = fake.position
    assert fake.set_servo_cartesian([pose[0] + 20, *pose[1:]]) == 1
    assert fake.error_code == 60 and fake.state == 4
    assert fake.set_state(0) == 1                               # error not cleared
    fake.clean_error()
    assert fake.set_state(0) == -2                              # clean_error needs motion_enable again
    ready(fake, 1)
    fake.set_reduced_tcp_boundary([pose[0] + 2, pose[0] - 100, 300, -300, 600, 0])
    fake.set_fence_mode(True)
    assert fake.boundary is None                                # takes effect at set_reduced_mode(True)
    fake.set_reduced_mode(True)
    assert fake.set_servo_cartesian([pose[0] + 1, *pose[1:]]) == 0
    assert fake.set_servo_cartesian([pose[0] + 3, *pose[1:]]) == 1
    assert fake.error_code == 35


def test_fake_command_cache_warns_at_its_limit_and_moves_in_millimetres():
    fake = FakeXArmAPI(IP, realtime=False, cache_limit=3)
    ready(fake, 0)
    x, y, z, roll, pitch, yaw = fake.position
    for k in range(3):
        assert fake.set_position(x + 10 * (k + 1), y, z, roll, pitch, yaw, speed=100, mvacc=1000) == 0
    assert fake.cmd_num == 3
    assert fake.set_position(x + 40, y, z, roll, pitch, yaw) == 2 and fake.warn_code == 11
    for _ in range(100):
        fake.tick(0.01)
    assert fake.cmd_num == 0 and fake.state == 2
    assert fake.position[0] == pytest.approx(x + 30, abs=0.15)   # IK tolerance 0.1 mm


def test_fake_reports_through_callbacks_in_sdk_units():
    fake = FakeXArmAPI(IP, realtime=False)
    reports, changes = [], []
    fake.register_report_callback(reports.append)
    fake.register_report_location_callback(reports.append, report_joints=False)
    fake.register_state_changed_callback(changes.append)
    fake.tick(0.01)
    full, location = reports
    assert set(full) >= {"cartesian", "joints", "state", "error_code", "warn_code", "cmdnum"}
    assert set(location) == {"cartesian"}
    assert full["cartesian"][:3] == pytest.approx(1000 * fake.pose_m[0]) and len(full["joints"]) == 7
    assert full["joints"][:6] == pytest.approx(np.degrees(fake.joints_rad))
    ready(fake, 0)
    fake.tick(0.01)
    assert changes[-1] == {"state": 2}
    before = len(reports)
    fake.release_report_callback(reports.append)
    fake.release_report_location_callback(reports.append)
    fake.tick(0.01)
    assert len(reports) == before


def test_fake_gripper_with_wait_motion_waits_for_the_arm():
    fake = FakeXArmAPI(IP, realtime=False)
    ready(fake, 0)
    x, *rest = fake.position
    fake.set_position(x + 50, *rest, speed=50, mvacc=500)
    fake.tick(0.05)
    fake.set_gripper_position(400, wait_motion=False, auto_enable=True)
    assert fake.violations == []
    fake.set_gripper_position(300)
    assert "wait_motion=True" in fake.violations[-1]


def test_free_drive_records_a_guided_demonstration(arm, tmp_path):
    from drivers.kinematics import HOME
    from drivers.recorder import record_robot

    robot, fake = arm
    guided = np.array(HOME, dtype=float)
    samples = []

    def person_moves_the_arm() -> bool:
        samples.append(robot.state().position.copy())
        guided[0] += 0.01
        fake.drag(guided)
        time.sleep(0.02)
        return len(samples) >= 20

    out = record_robot(robot, tmp_path / "demo.csv", rate=100.0, stop=person_moves_the_arm, log=lambda *_: None)
    assert fake.violations == []
    assert fake.mode == 1  # back in servo mode once the person is done
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert len(rows) >= 10
    assert np.linalg.norm(rows[-1, 1:4] - rows[0, 1:4]) > 0.02  # the guided motion was recorded
