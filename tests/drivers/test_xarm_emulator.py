"""The emulated controller as the plain xarm-python-sdk sees it (no driver in between): the behaviour the
driver depends on, and the hazards it must guard against."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from xarm_emulated import emulator_on, next_host, wait_until

pytestmark = pytest.mark.slow  # the real SDK against the emulated controller, in real time

TOOL_KG = 0.85    # the tool's mass in drivers/sim/assets/xarm6.xml (gripper, fingers, camera: CellArm.tool_mass)

xarm_wrapper = pytest.importorskip("xarm.wrapper")


@contextmanager
def sdk_on(**options) -> Iterator[tuple]:
    """An emulator (XArmEmulator `options`) on a host of its own and the plain SDK connected to it."""
    host = next_host()
    with emulator_on(host, **options) as emulator:
        api = xarm_wrapper.XArmAPI(host, is_radian=False)
        try:
            yield emulator, api
        finally:
            api.disconnect()


@pytest.fixture
def sdk():
    with sdk_on() as pair:
        yield pair


@pytest.fixture
def sdk_with_payload():
    """The emulator with the tool's payload saved: the arm does not sag under the tool."""
    with sdk_on(tcp_load=[TOOL_KG, 0.0, 0.0, 0.0]) as pair:
        yield pair


def ready(api, mode: int) -> None:
    assert api.motion_enable(True) == 0 and api.set_mode(mode) == 0 and api.set_state(0) == 0
    wait_until(lambda: api.get_state() == (0, 2) and api.mode == mode, 2.0, f"mode {mode}")


def flange_mm(emulator) -> np.ndarray:
    """The simulated flange's position (mm): the MJCF's `flange` site."""
    with emulator.physics.lock:
        return 1000.0 * emulator.cell.data.site("flange").xpos.copy()


def test_the_sdk_connects_and_reads_the_pose_of_the_simulated_arm(sdk):
    """With the power-on TCP offset of 0 (a controller after clean_conf) the pose is the flange's."""
    emulator, api = sdk
    assert api.connected and api.version_number == (2, 6, 0)
    assert api.get_position(is_radian=False)[0] == 0
    # the report is at most one report period old: compared once the arm has settled from power-on
    wait_until(lambda: np.allclose(api.get_position(is_radian=False)[1][:3], flange_mm(emulator), atol=0.05), 2.0,
               "the reported pose at the flange")
    assert emulator.controller.unknown_registers == set()


def test_a_mode_takes_effect_at_set_state_0_and_an_error_blocks_it(sdk):
    emulator, api = sdk
    api.motion_enable(True)
    api.set_mode(1)
    time.sleep(0.3)
    assert api.mode == 0                              # not before set_state(0)
    emulator.inject("collision")
    assert api.set_state(0) == 0                      # the SDK masks the refusal ...
    assert api.get_state() == (0, 4) and api.get_err_warn_code() == (0, [31, 0])   # ... the controller did not
    assert api.clean_error() == 0 and api.get_state()[1] == 4                       # still stopped
    ready(api, 1)


def test_servo_steps_faster_than_the_reduced_speed_allows_raise_c60(sdk_with_payload):
    emulator, api = sdk_with_payload
    api.set_reduced_max_tcp_speed(100)
    api.set_reduced_mode(True)
    ready(api, 1)
    _, pose = api.get_position(is_radian=False)
    for _ in range(20):                               # 1 mm every 10 ms: 0.1 m/s, under 1.2 x 100 mm/s
        pose[0] += 1.0
        assert api.set_servo_cartesian(pose) == 0
        time.sleep(0.01)
    assert api.get_err_warn_code()[1][0] == 0
    pose[0] += 3.0                                    # 3 mm in one period: 0.3 m/s
    api.set_servo_cartesian(pose)
    assert api.get_err_warn_code()[1][0] == 60
    pose[0] += 1.0
    assert api.set_servo_cartesian(pose) == 1         # refused: the controller has an error


def test_a_target_outside_the_fenced_boundary_raises_c35(sdk):
    emulator, api = sdk
    api.set_reduced_tcp_boundary([500, 150, 300, -300, 400, 50])
    api.set_reduced_mode(True)
    api.set_fence_mode(True)
    ready(api, 0)
    _, pose = api.get_position(is_radian=False)
    api.set_position(600, pose[1], pose[2], *pose[3:], speed=100, wait=False)
    wait_until(lambda: api.get_err_warn_code()[1][0] == 35, 2.0, "C35")


def test_queued_moves_keep_running_after_the_client_goes_away(sdk):
    """The hazard behind audit finding 8: nothing but the controller stops a queue."""
    emulator, api = sdk
    ready(api, 0)
    _, pose = api.get_position(is_radian=False)
    for k in range(1, 6):
        api.set_position(pose[0] + 20 * k, pose[1], pose[2], *pose[3:], speed=50, radius=5, wait=False)
    api.disconnect()
    time.sleep(0.3)
    _, before, _ = emulator.arm.measured()
    time.sleep(0.5)
    _, after, _ = emulator.arm.measured()
    # still moving without a client (a speed sample could fall between two moves: compare positions)
    assert len(emulator.controller.moves) > 0 and np.linalg.norm(after - before) > 0.01
