"""The emulated controller's pause, stop and system reset, and several clients on one controller, as the
plain xarm-python-sdk sees them (the vendor sources are cited in drivers/xarm/emulator/controller.py)."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
from test_xarm_emulator import TOOL_KG, flange_mm, ready, sdk_on, xarm_wrapper
from xarm_emulated import wait_until

pytestmark = pytest.mark.slow

PAYLOAD = [TOOL_KG, 0.0, 0.0, 0.0]


def settled(emulator, since: float) -> None:
    wait_until(lambda: emulator.rest_time(since) is not None, 3.0, "the arm at rest")


def test_a_pause_at_rest_keeps_the_newest_servo_target_and_resume_jumps_to_it():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        assert api.set_state(3) == 0 and api.get_state() == (0, 3)    # paused from state 2 (at rest)
        start = flange_mm(emulator)
        _, pose = api.get_position(is_radian=False)
        for _ in range(15):                                           # targets are taken while paused ...
            pose[0] += 1.0
            assert api.set_servo_cartesian(pose) == 0
            time.sleep(0.01)
        time.sleep(0.1)
        assert np.linalg.norm(flange_mm(emulator) - start) < 0.2      # ... and nothing moves
        t_resume = time.monotonic()
        api.set_state(0)
        settled(emulator, t_resume)
        assert np.linalg.norm(flange_mm(emulator) - pose[:3]) < 0.5  # at the newest target at once:
        assert max(v for _, v in emulator.physics.speeds(t_resume)) > 0.4   # 15 mm in one period
        assert api.get_err_warn_code() == (0, [0, 0]) and emulator.controller.mode == 1


def test_a_pause_mid_queue_keeps_the_cache_and_a_new_move_and_resume_finishes_them():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 0)
        _, pose = api.get_position(is_radian=False)
        x0 = pose[0]
        for dx in (40.0, 80.0):
            api.set_position(x0 + dx, *pose[1:], speed=100, wait=False)
        time.sleep(0.2)
        t_pause = time.monotonic()
        api.set_state(3)
        settled(emulator, t_pause)
        paused_at = flange_mm(emulator)
        assert x0 + 5 < paused_at[0] < x0 + 40 and api.get_state() == (0, 3) and api.get_cmdnum() == (0, 2)
        other = xarm_wrapper.XArmAPI(emulator.host, is_radian=False, check_is_pause=False)  # the SDK waits else
        try:
            other.set_position(x0 + 80, pose[1] + 30, *pose[2:], speed=100, wait=False)
            time.sleep(0.3)
            assert api.get_state() == (0, 3) and api.get_cmdnum() == (0, 3)     # cached, still paused
            assert np.linalg.norm(flange_mm(emulator) - paused_at) < 0.2
        finally:
            other.disconnect()
        api.set_state(0)
        wait_until(lambda: api.get_cmdnum() == (0, 0) and api.get_state() == (0, 2), 5.0, "the queue done")
        assert np.allclose(flange_mm(emulator)[:2], [x0 + 80, pose[1] + 30], atol=0.5)


def test_a_stop_drops_the_cache_and_the_servo_target_goes_to_mode_0_and_discards_commands():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        _, pose = api.get_position(is_radian=False)
        api.set_state(3)
        pose[0] += 10.0
        api.set_servo_cartesian(pose)                         # a target held by the pause ...
        api.set_state(4)
        assert api.get_state() == (0, 4) and emulator.controller.mode == 0   # SDK#80: out of servo mode
        assert api.set_state(3) == 0 and api.get_state() == (0, 4)           # a pause does not leave it
        start = flange_mm(emulator)
        api.set_state(0)
        wait_until(lambda: api.get_state() == (0, 2), 1.0, "ready")
        time.sleep(0.2)
        assert emulator.controller.mode == 0 and np.linalg.norm(flange_mm(emulator) - start) < 0.2  # ... dropped
        _, pose = api.get_position(is_radian=False)
        api.set_position(pose[0] + 50, *pose[1:], speed=100, wait=False)
        time.sleep(0.1)
        api.set_state(4)
        assert api.get_cmdnum() == (0, 0)
        assert api.set_position(pose[0] + 50, *pose[1:], speed=100, wait=False) == 9   # not ready: discarded
        assert api.get_cmdnum() == (0, 0)


@pytest.mark.parametrize("write", ["offset", "payload"])
def test_a_tcp_offset_or_payload_write_resets_the_system_after_the_reset_delay(write):
    with sdk_on(tcp_load=PAYLOAD, reset_delay=0.3) as (emulator, api):
        ready(api, 0)
        _, pose = api.get_position(is_radian=False)
        api.set_position(pose[0] + 100, *pose[1:], speed=50, wait=False)
        time.sleep(0.1)
        t_write = time.monotonic()
        if write == "offset":
            assert api.set_tcp_offset([0, 0, 10, 0, 0, 0], wait=False) == 0
        else:
            assert api.set_tcp_load(0.5, [0, 0, 40]) == 0
        assert api.get_state() == (0, 1) and api.get_cmdnum() == (0, 1)      # the reset takes a while
        wait_until(lambda: api.get_state() == (0, 5), 1.0, "state 5")
        assert time.monotonic() - t_write > 0.25
        assert emulator.controller.mode == 0 and api.get_cmdnum() == (0, 0)  # the cache cleared
        settled(emulator, t_write)
        assert emulator.controller.settings.tcp_offset[2] == (10.0 if write == "offset" else 0.0)
        assert emulator.controller.settings.tcp_load[0] == pytest.approx(0.5 if write == "payload" else TOOL_KG)
        ready(api, 1)


def test_a_payload_written_while_not_ready_is_refused_and_not_stored():
    with sdk_on() as (emulator, api):
        assert api.get_state() == (0, 4)
        assert api.set_tcp_load(0.82, [0, 0, 48]) == 9            # the SDK checks it as a motion command
        time.sleep(0.1)
        assert emulator.controller.settings.tcp_load == [0.0] * 4


def test_the_unmodified_sdks_set_collision_sensitivity_ends_in_state_5():
    """The SDK sends set_state(0) right after the write; the reset lands after it."""
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        assert api.set_collision_sensitivity(2) == 0
        wait_until(lambda: api.get_state() == (0, 5), 1.0, "state 5")
        assert emulator.controller.mode == 0 and emulator.controller.settings.collision_sensitivity == 2
        time.sleep(0.2)
        assert api.get_state() == (0, 5)


def test_two_clients_command_one_controller_one_streaming_the_other_pausing_and_resuming():
    with sdk_on(tcp_load=PAYLOAD) as (emulator, api):
        ready(api, 1)
        other = xarm_wrapper.XArmAPI(emulator.host, is_radian=False)
        codes, stop = [], threading.Event()
        _, pose = api.get_position(is_radian=False)

        def stream():
            while not stop.is_set() and pose[0] < 500:
                pose[0] += 0.5
                codes.append(api.set_servo_cartesian(pose))
                time.sleep(0.01)
        streamer = threading.Thread(target=stream)
        try:
            streamer.start()
            time.sleep(0.3)
            t_pause = time.monotonic()
            assert other.set_state(3) == 0
            settled(emulator, t_pause)
            held = flange_mm(emulator)
            time.sleep(0.3)
            assert api.get_state() == (0, 3) and np.linalg.norm(flange_mm(emulator) - held) < 0.2
            assert other.set_state(0) == 0
            wait_until(lambda: flange_mm(emulator)[0] > held[0] + 10, 5.0, "on to the streamer's newest target")
        finally:
            stop.set()
            streamer.join()
            other.disconnect()
        assert codes and set(codes) == {0} and api.get_err_warn_code() == (0, [0, 0])


def _port(sock: socket.socket) -> int | None:
    """The local port of a socket the controller holds, None once it closed it (a closed socket's
    getsockname fails)."""
    try:
        return sock.getsockname()[1]
    except OSError:
        return None


def test_at_most_five_connections_per_port_a_sixth_is_closed_at_once():
    with sdk_on() as (emulator, api):                 # the SDK holds one command connection
        held = [socket.create_connection((emulator.host, 502), timeout=1.0) for _ in range(4)]
        sixth = socket.create_connection((emulator.host, 502), timeout=1.0)
        try:
            assert sixth.recv(1) == b""                # closed by the controller
            assert api.get_state()[0] == 0             # the others still served
            held.pop().close()
            wait_until(lambda: sum(_port(c) == 502 for c in list(emulator._clients)) < 5, 5.0,
                       "the closed connection let go by the controller")
            late = xarm_wrapper.XArmAPI(emulator.host, is_radian=False)
            try:
                assert late.connected and late.get_state() == (0, 4)
            finally:
                late.disconnect()
        finally:
            for sock in (*held, sixth):
                sock.close()
