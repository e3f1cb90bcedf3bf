"""The xArm controller's byte formats, as xarm-python-sdk reads and writes them.

Command socket (TCP 502): each request is a Modbus-TCP-like frame, big-endian header
`transaction u16, protocol u16 (2; 3 once the SDK's heartbeat is on), length u16 (1 + payload),
register u8`, then the payload (`xarm/core/wrapper/uxbus_cmd_tcp.py: send_modbus_request`). The reply
repeats transaction, protocol and register, with length 2 + data, then a status byte (0x40 the controller
has an error, 0x20 a warning, 0x10 not ready to move; `check_private_protocol`) and the data.

Report sockets: a big-endian u32 size, then the fields `xarm/x3/base.py: _handle_report_data` parses:
integers big-endian, floats little-endian fp32, positions in mm, angles in radians. Port 30003 (real) is
87 bytes; 30001 (normal) 145; 30002 (rich) 245, normal plus arm type, limits and servo codes.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

HEADER = struct.Struct(">HHHB")
STATUS_ERROR, STATUS_WARN, STATUS_NOT_READY = 0x40, 0x20, 0x10
# A request the controller cannot carry out: the SDK reads this bit as code 10, "the result is invalid or
# execution failed" (`check_private_protocol`); which requests a real controller answers so is not documented
STATUS_INVALID = 0x08
MAX_FRAME = 1024        # bytes of register and payload: a longer declared length is not the SDK speaking
PROTOCOL = 2            # the SDK's private Modbus-TCP protocol (`uxbus_cmd_tcp.py: PRIVATE_MODBUS_TCP_PROTOCOL`)
HEARTBEAT_PROTOCOL = 1  # the SDK's HeartBeatThread frames: protocol 1, nothing to answer

REAL_SIZE, NORMAL_SIZE, RICH_SIZE = 87, 145, 245


@dataclass(frozen=True)
class Request:
    transaction: int
    protocol: int
    register: int
    payload: bytes
    malformed: bool = False   # a frame whose declared length cannot be a request (answered as invalid)


def split_frames(buffer: bytes) -> tuple[list[Request], bytes]:
    """The complete requests at the front of `buffer`, and the bytes left over. A frame declaring no
    register (length 0) is a malformed request of its 6 header bytes; one declaring more than MAX_FRAME
    takes what was received with it (the stream cannot be resynchronised)."""
    requests = []
    while len(buffer) >= 6:
        transaction, protocol, length = struct.unpack_from(">HHH", buffer)
        if not 1 <= length <= MAX_FRAME:
            requests.append(Request(transaction, protocol, 0, b"", malformed=True))
            buffer = buffer[6:] if length < 1 else b""
            continue
        end = 6 + length
        if len(buffer) < end:
            break
        requests.append(Request(transaction, protocol, buffer[6], bytes(buffer[7:end])))
        buffer = buffer[end:]
    return requests, buffer


def reply(request: Request, status: int, data: bytes = b"") -> bytes:
    """The controller's answer to `request`."""
    return HEADER.pack(request.transaction, request.protocol, len(data) + 2, request.register) + \
        bytes([status]) + data


def floats(payload: bytes, count: int, offset: int = 0) -> list[float]:
    """`count` little-endian fp32 from `payload` (the SDK's `BytesData.from_fp32_list`); struct.error for a
    payload too short, ValueError for a NaN or an infinity."""
    values = list(struct.unpack_from(f"<{count}f", payload, offset))
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"non-finite value in {values}")
    return values


def pack_floats(values) -> bytes:
    values = list(values)
    return struct.pack(f"<{len(values)}f", *values)


@dataclass
class Snapshot:
    """What one report says: the controller's state and the measured arm."""

    state: int = 4
    mode: int = 0
    cmdnum: int = 0
    joints: tuple = (0.0,) * 7               # rad, 7 values (the 7th unused on an xArm6)
    pose: tuple = (0.0,) * 6                 # x, y, z mm, roll, pitch, yaw rad (TCP)
    torques: tuple = (0.0,) * 7
    mtbrake: int = 0
    mtable: int = 0
    error_code: int = 0
    warn_code: int = 0
    tcp_offset: tuple = (0.0,) * 6           # mm, rad
    tcp_load: tuple = (0.0,) * 4             # kg, centre of mass mm
    collision_sensitivity: int = 3
    teach_sensitivity: int = 3
    gravity: tuple = (0.0, 0.0, -1.0)
    limits: tuple = field(default=(0.0,) * 12)  # tcp jerk/acc/speed, joint jerk/acc/speed, rot jerk/acc


def _state_mode(s: Snapshot) -> int:
    return (s.state & 0x0F) | ((s.mode & 0x0F) << 4)


def report_real(s: Snapshot) -> bytes:
    """Port 30003, 100 Hz: state and mode, cmdnum, joints, TCP pose, torques (no error codes)."""
    body = struct.pack(">BH", _state_mode(s), s.cmdnum) + pack_floats(s.joints) + pack_floats(s.pose) + \
        pack_floats(s.torques)
    return struct.pack(">I", REAL_SIZE) + body


def report_normal(s: Snapshot) -> bytes:
    """Port 30001: the real report plus brakes, enables, error and warning, TCP offset and load."""
    body = report_real(s)[4:] + bytes([s.mtbrake, s.mtable, s.error_code, s.warn_code]) + \
        pack_floats(s.tcp_offset) + pack_floats(s.tcp_load) + \
        bytes([s.collision_sensitivity, s.teach_sensitivity]) + pack_floats(s.gravity)
    return struct.pack(">I", NORMAL_SIZE) + body


def report_rich(s: Snapshot) -> bytes:
    """Port 30002, 5 Hz: the normal report plus arm type and axes, motion limits and servo codes."""
    body = report_normal(s)[4:] + bytes([6, 6, 0, 0, 0, 0]) + b"\0" * 30 + pack_floats(s.limits) + b"\0" * 16
    return struct.pack(">I", RICH_SIZE) + body
