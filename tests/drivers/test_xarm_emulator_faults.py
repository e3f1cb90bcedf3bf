"""The emulated controller's faults and its gripper, through the plain xarm-python-sdk."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from test_xarm_emulator import TOOL_KG, flange_mm, ready, sdk_on
from xarm_emulated import emulator_on, next_host, wait_until

from drivers.xarm.emulator import FAULTS
from drivers.xarm.emulator.cli import parse_fault

pytestmark = pytest.mark.slow

PAYLOAD = [TOOL_KG, 0.0, 0.0, 0.0]


def opening(emulator) -> float:
    return emulator.arm.gripper_position()


def test_every_fault_can_be_injected_by_name_and_an_unknown_one_names_them_all():
    with emulator_on(next_host()) as emulator:
        for fault in FAULTS:
            emulator.inject(fault)
            assert parse_fault(f"{fault}@1.5") == (fault, 1.5)
        with pytest.raises(ValueError, match="gripper-stuck"):
            emulator.inject("meteor")


def test_pause_resume_operator_stop_and_reconfigure_act_as_another_clients_commands():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        emulator.inject("pause")
        assert api.get_state() == (0, 3)
        emulator.inject("resume")
        assert api.get_state() == (0, 2) and emulator.controller.mode == 1
        emulator.inject("operator-stop")
        assert api.get_state() == (0, 4) and emulator.controller.mode == 0
        ready(api, 1)
        offset = list(emulator.controller.settings.tcp_offset)
        emulator.inject("reconfigure")
        wait_until(lambda: api.get_state() == (0, 5), 1.0, "the system reset")
        assert emulator.controller.mode == 0 and emulator.controller.settings.tcp_offset == offset


def test_a_foreign_servo_target_moves_the_arm_5_mm_in_mode_1_only():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 0)
        start = flange_mm(emulator)
        emulator.inject("foreign-servo")
        time.sleep(0.2)
        assert np.linalg.norm(flange_mm(emulator) - start) < 0.1       # discarded in mode 0
        ready(api, 1)
        emulator.inject("foreign-servo")
        wait_until(lambda: flange_mm(emulator)[2] > start[2] + 4.8, 0.5, "the arm 5 mm up")
        assert api.get_err_warn_code() == (0, [0, 0])


def test_a_gripper_moves_only_while_enabled_and_reports_its_status():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 0)
        assert opening(emulator) > 840
        api.set_gripper_position(200, wait=False)                 # never enabled: the target is dropped
        time.sleep(0.5)
        assert opening(emulator) > 840 and api.get_gripper_status() == (0, 0)
        assert api.set_gripper_enable(True) == 0
        time.sleep(0.3)
        assert opening(emulator) > 840                            # enabling moves nothing
        api.set_gripper_position(200, wait=False)
        wait_until(lambda: api.get_gripper_status() == (0, 1), 3.0, "moving")
        wait_until(lambda: api.get_gripper_status() == (0, 0), 3.0, "arrived")
        assert abs(opening(emulator) - 200) < 5 and api.get_gripper_version() == (0, "3.4.3")
        with emulator.physics.lock:                               # no control period in between:
            api.set_gripper_position(800, wait=False)             # a target, then disabled before
            api.set_gripper_enable(False)                         # the fingers could start
        time.sleep(0.3)
        assert abs(opening(emulator) - 200) < 5                   # a disabled gripper is not driven


def test_stuck_fingers_hold_their_opening_take_targets_and_report_no_error():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 0)
        api.set_gripper_enable(True)
        emulator.inject("gripper-stuck")
        before = opening(emulator)
        assert api.set_gripper_position(300, wait=False) == 0
        time.sleep(0.5)
        assert abs(opening(emulator) - before) < 2 and api.get_gripper_err_code() == (0, 0)
        assert api.get_gripper_status() == (0, 2)                 # stalled short of the target: "grasping"


def test_a_pulled_cable_answers_nothing_closes_nothing_and_delivers_what_it_held_when_plugged():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        api.set_timeout(0.3)
        report = socket.create_connection((emulator.host, 30003), timeout=1.0)
        try:
            assert report.recv(4096)
            _, pose = api.get_position(is_radian=False)
            start = flange_mm(emulator)
            emulator.inject("pull-cable")
            time.sleep(0.05)
            pose[2] += 5.0
            assert api.set_servo_cartesian(pose) != 0 and api.get_state()[0] != 0   # no reply in time
            time.sleep(0.2)
            assert np.linalg.norm(flange_mm(emulator) - start) < 0.1            # the last target holds
            report.settimeout(0.3)
            while True:                                     # what was sent before the pull, then nothing
                try:
                    assert report.recv(65536), "the report socket was closed"
                except TimeoutError:
                    break
            assert api.connected
            emulator.inject("plug-cable")
            wait_until(lambda: flange_mm(emulator)[2] > start[2] + 4.8, 0.5, "the held target delivered")
            assert report.recv(4096) and api.get_state()[0] == 0
        finally:
            report.close()


def test_a_queue_runs_on_while_the_cable_is_pulled():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 0)
        _, pose = api.get_position(is_radian=False)
        api.set_position(pose[0] + 60, *pose[1:], speed=100, wait=False)
        emulator.inject("pull-cable")
        start = flange_mm(emulator)
        wait_until(lambda: flange_mm(emulator)[0] > start[0] + 20, 5.0, "the queued move going on unplugged")
        emulator.inject("plug-cable")
