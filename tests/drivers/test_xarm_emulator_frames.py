"""Malformed requests to the emulated controller, on a raw socket: each is answered with the invalid bit
(the SDK's code 10) and changes nothing, and the connection goes on serving."""

from __future__ import annotations

import os
import socket
import struct

import pytest
from xarm_emulated import emulator_on, next_host

from drivers.xarm.emulator import wire

pytestmark = pytest.mark.slow  # an emulated controller in real time


@pytest.fixture
def link():
    with emulator_on(next_host()) as emulator:
        with socket.create_connection((emulator.host, emulator.ports.command), timeout=2.0) as sock:
            yield emulator, sock


def _frame(register: int, payload: bytes = b"", transaction: int = 7, length: int | None = None) -> bytes:
    return struct.pack(">HHHB", transaction, wire.PROTOCOL, 1 + len(payload) if length is None else length,
                       register) + payload


def _replies(sock: socket.socket, count: int) -> list[tuple[int, int, bytes]]:
    """`count` replies: (register, status, data)."""
    data, got = b"", []
    while len(got) < count:
        data += sock.recv(4096)
        while len(data) >= 7:
            _, _, length, register = struct.unpack_from(">HHHB", data)
            if len(data) < 6 + length:
                break
            got.append((register, data[7], data[8:6 + length]))
            data = data[6 + length:]
    return got


def _version_answered(sock) -> bool:
    sock.sendall(_frame(1))
    register, status, data = _replies(sock, 1)[0]
    return register == 1 and not status & wire.STATUS_INVALID and data.startswith(b"6,6,")


@pytest.mark.parametrize("register, payload", [(12, b""), (52, b"\x00\x01"), (124, b"\x09"), (30, b"\x00" * 8),
                                               (19, b""), (35, b"\x00" * 5)])
def test_a_payload_too_short_for_its_register_is_answered_invalid(link, register, payload):
    emulator, sock = link
    before = (emulator.controller.state, emulator.controller.mode, list(emulator.controller.settings.boundary))
    sock.sendall(_frame(register, payload))
    [(answered, status, _)] = _replies(sock, 1)
    assert answered == register and status & wire.STATUS_INVALID
    assert (emulator.controller.state, emulator.controller.mode, list(emulator.controller.settings.boundary)) == before
    assert _version_answered(sock)


def test_a_frame_declaring_no_register_does_not_stall_the_connection(link):
    _, sock = link
    sock.sendall(_frame(0, length=0)[:6] + _frame(1))
    (_, status, _), (register, _, data) = _replies(sock, 2)
    assert status & wire.STATUS_INVALID and register == 1 and data.startswith(b"6,6,")


@pytest.mark.parametrize("values", [[float("nan")] * 9, [1.0, 2.0, float("inf")] + [0.0] * 6])
def test_a_non_finite_number_is_answered_invalid_and_not_stored(link, values):
    emulator, sock = link
    sock.sendall(_frame(21, struct.pack("<9f", *values)) + _frame(47, struct.pack("<f", float("nan"))))
    statuses = [status for _, status, _ in _replies(sock, 2)]
    assert all(status & wire.STATUS_INVALID for status in statuses)
    assert len(emulator.controller.moves) == 0 and emulator.controller.settings.reduced_speed == 250.0


def test_garbage_is_answered_or_dropped_and_the_controller_serves_on(link):
    """Random bytes parse as frames of any length: each is answered (invalid or not), or waits for bytes
    that never come; the client thread survives and a new connection is served."""
    emulator, sock = link
    sock.sendall(os.urandom(3000))
    sock.settimeout(0.5)
    try:
        while sock.recv(65536):
            pass
    except TimeoutError:
        pass
    with socket.create_connection((emulator.host, emulator.ports.command), timeout=2.0) as fresh:
        assert _version_answered(fresh)
