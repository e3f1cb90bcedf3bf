"""The emulated controller's servo judgement (receive cycle, C60, C24), its TCP offset, joint limits by
serial number and payload, as the plain xarm-python-sdk sees them."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_xarm_emulator import TOOL_KG, flange_mm, ready, sdk_on
from xarm_emulated import next_host, wait_until

from drivers import kinematics
from drivers.xarm.emulator import XArmEmulator, wire

pytestmark = pytest.mark.slow

PAYLOAD = [TOOL_KG, 0.0, 0.0, 0.0]
GRIPPER_OFFSET = [0.0, 0.0, 1000.0 * kinematics.TCP_OFFSET, 0.0, 0.0, 0.0]


def measured_joints(emulator) -> np.ndarray:
    q, _, _ = emulator.arm.measured()
    return q


def test_two_servo_commands_in_one_receive_cycle_are_recorded_not_an_error():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        _, pose = api.get_position(is_radian=False)
        for _ in range(10):                       # one command every 10 ms: no violation
            pose[0] += 0.2
            api.set_servo_cartesian(pose)
            time.sleep(0.01)
        assert emulator.controller.servo_violations == []
        t0 = time.monotonic()
        for _ in range(20):                       # pairs sent back to back (well under 4 ms apart)
            for _ in range(2):
                pose[0] += 0.2
                api.set_servo_cartesian(pose)
            time.sleep(0.02)
        violations = emulator.controller.servo_violations
        assert len(violations) >= 10 and all(t >= t0 for t in violations)
        assert api.get_err_warn_code() == (0, [0, 0])


def test_c60_is_judged_from_the_real_arrival_interval():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        api.set_reduced_max_tcp_speed(250)        # C60 above 1.2 x 0.25 m/s
        api.set_reduced_mode(True)
        ready(api, 1)
        _, pose = api.get_position(is_radian=False)
        api.set_servo_cartesian(pose)
        time.sleep(0.05)
        pose[0] += 8.0                            # 8 mm 50 ms (or more) after the last command: 0.16 m/s
        api.set_servo_cartesian(pose)
        assert api.get_err_warn_code() == (0, [0, 0])
        pose[0] += 10.0                           # 10 mm right after: over 0.3 m/s however late it arrives
        api.set_servo_cartesian(pose)
        assert api.get_err_warn_code() == (0, [60, 0])


def test_a_second_command_in_a_receive_cycle_is_judged_against_the_earlier_cycles_target():
    """On chosen arrival times (the controller alone, no SDK): the newest target of a cycle is what moves."""
    emulator = XArmEmulator(next_host())         # not started
    c = emulator.controller

    def send(register: int, payload: bytes, now: float) -> None:
        c.handle(wire.Request(1, wire.PROTOCOL, register, payload), now)
    t0 = 1000.0005                                # 0.5 ms into a 4 ms receive cycle
    for register, payload in ((11, bytes([8, 1])), (19, bytes([1])), (12, bytes([0]))):
        send(register, payload, t0)
    c.settings.reduced_mode, c.settings.reduced_speed = True, 250.0
    pose = [*(1000 * c.pose.position), *c.pose.rotation.as_euler("xyz"), 0.0, 0.0, 0.0]

    def servo(dx: float, now: float) -> None:
        send(30, wire.pack_floats([pose[0] + dx, *pose[1:]]), now)
    servo(0.0, t0)
    servo(2.5, t0 + 0.0200)                       # cycle k
    servo(5.0, t0 + 0.0203)                       # cycle k again: 5 mm from t0's target over 20.3 ms
    assert c.error_code == 0 and c.servo_violations == [t0 + 0.0203]
    servo(7.5, t0 + 0.0245)                       # cycle k + 1: 2.5 mm from the newest over 4.2 ms
    assert c.error_code == 60


def test_a_servo_target_too_fast_for_the_reduced_joint_speed_raises_c24():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        api.set_reduced_max_tcp_speed(1000)
        api.set_reduced_max_joint_speed(0.5, is_radian=True)
        api.set_reduced_mode(True)
        ready(api, 1)
        _, pose = api.get_position(is_radian=False)
        for _ in range(10):                       # yaw 0.1 deg every 10 ms: about 0.17 rad/s
            pose[5] += 0.1
            assert api.set_servo_cartesian(pose) == 0
            time.sleep(0.01)
        assert api.get_err_warn_code() == (0, [0, 0])
        pose[5] += 3.0                            # 3 deg in 10 ms: over 5 rad/s (the TCP does not move)
        api.set_servo_cartesian(pose)
        assert api.get_err_warn_code() == (0, [24, 0])


def test_the_pose_is_the_flange_until_a_tcp_offset_and_then_the_tcp_of_that_offset():
    with sdk_on() as (emulator, api):
        # the first reports can be of the arm before it settled from power-on (0.15 mm higher)
        wait_until(lambda: np.allclose(api.get_position(is_radian=False)[1][:3], flange_mm(emulator), atol=0.05),
                   2.0, "the reported pose at the flange")
        api.set_tcp_offset(GRIPPER_OFFSET, wait=False)
        wait_until(lambda: emulator.controller.tool.translation[2] > 0, 1.0, "the offset in effect")
        _, pose = api.get_position(is_radian=False)
        position, quat = kinematics.fk(measured_joints(emulator))
        assert np.allclose(pose[:3], 1000 * position, atol=0.1)
        turn = Rotation.from_euler("xyz", pose[3:], degrees=True) * Rotation.from_quat(quat).inv()
        assert turn.magnitude() < 1e-3   # the report and the joints read up to a report apart, the arm settling
        wait_until(lambda: api.tcp_offset == pytest.approx(GRIPPER_OFFSET, abs=1e-3), 1.0, "the offset reported")


TILTED_OFFSET = [10.0, -20.0, 150.0, 0.1, -0.2, 0.3]      # mm and rad (what the SDK sends)


def simulated_tcp(emulator, offset) -> tuple[np.ndarray, Rotation]:
    """The TCP of `offset` on the simulated flange (the MJCF's `flange` site): mm and rotation."""
    with emulator.physics.lock:
        site = emulator.cell.data.site("flange")
        flange = np.eye(4)
        flange[:3, :3], flange[:3, 3] = site.xmat.reshape(3, 3), site.xpos
    tool = np.eye(4)
    tool[:3, :3] = Rotation.from_euler("xyz", offset[3:]).as_matrix()
    tool[:3, 3] = np.array(offset[:3]) / 1000
    tcp = flange @ tool
    return 1000 * tcp[:3, 3], Rotation.from_matrix(tcp[:3, :3])


def test_a_tilted_tcp_offset_is_composed_on_the_flange():
    with sdk_on(tcp_offset=TILTED_OFFSET, tcp_load=PAYLOAD) as (emulator, api):
        position, rotation = simulated_tcp(emulator, TILTED_OFFSET)
        _, pose = api.get_position(is_radian=True)
        assert np.allclose(pose[:3], position, atol=0.05)
        assert (Rotation.from_euler("xyz", pose[3:]) * rotation.inv()).magnitude() < 1e-4


def test_targets_are_poses_of_the_tcp_under_the_offset():
    with sdk_on(tcp_offset=TILTED_OFFSET, tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 0)
        _, pose = api.get_position(is_radian=False)
        target = [pose[0] + 40, pose[1] - 20, pose[2] + 10, pose[3], pose[4] - 10, pose[5]]
        assert api.set_position(*target, speed=100, wait=False) == 0
        wait_until(lambda: api.get_cmdnum() == (0, 0) and api.get_state() == (0, 2), 5.0, "the move done")
        wait_until(lambda: np.allclose(simulated_tcp(emulator, TILTED_OFFSET)[0], target[:3], atol=0.5), 5.0,
                   "the offset's TCP there")                              # the simulated arm settles
        _, rotation = simulated_tcp(emulator, TILTED_OFFSET)
        assert (Rotation.from_euler("xyz", target[3:], degrees=True) * rotation.inv()).magnitude() < 1e-3


@pytest.mark.parametrize(("serial", "error"), [("XF1300000001", 0), ("XF1305000001", 23)])
def test_the_serial_number_is_reported_and_sets_the_joint_limits(serial, error):
    """J2 at -117.5 deg: inside the XARM6_X4 limits (-118), outside XARM6_X4_1305's (-117)."""
    start, beyond = np.array([0.0, -2.02, -0.5, 0.0, 1.2, 0.0]), np.array([0.0, -2.05, -0.5, 0.0, 1.2, 0.0])
    with sdk_on(serial=serial, tcp_load=PAYLOAD) as (emulator, api):
        assert api.sn == serial and serial in api.version and api.get_robot_sn() == (0, serial)
        emulator.place_arm(start)
        ready(api, 0)
        flange = kinematics.joint_frames(beyond)[5]             # the TCP under the offset 0
        rpy = Rotation.from_matrix(flange[:3, :3]).as_euler("xyz", degrees=True)
        api.set_position(*(1000 * flange[:3, 3]), *rpy, speed=30, wait=False)
        if error:
            wait_until(lambda: api.get_err_warn_code() == (0, [error, 0]), 5.0, f"C{error}")
            assert measured_joints(emulator)[1] > -2.045
        else:
            wait_until(lambda: api.get_cmdnum() == (0, 0) and api.get_state() == (0, 2), 5.0, "the move done")
            assert api.get_err_warn_code() == (0, [0, 0]) and measured_joints(emulator)[1] < -2.045


def test_the_tool_sags_under_a_payload_set_below_its_mass():
    with sdk_on() as (emulator, api):                       # the payload 0 of a controller after clean_conf
        assert emulator.arm.tool_mass == pytest.approx(TOOL_KG)
        ready(api, 0)

        def sag() -> float:
            """mm from the commanded gripper TCP down to the simulated one, once the arm has settled."""
            time.sleep(1.0)
            _, measured, _ = emulator.arm.measured()
            commanded, _ = kinematics.fk(emulator.controller.q_cmd)
            return 1000 * float(commanded[2] - measured[2])
        unloaded = sag()
        assert api.set_tcp_load(TOOL_KG, [0, 0, 48]) == 0
        loaded = sag()
        assert unloaded > 0.5 and abs(loaded) < 0.05, (unloaded, loaded)
