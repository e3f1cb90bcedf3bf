"""A bounded ZeroMQ server: REP and PUB sockets speaking ZMTP 3.0 (NULL security) on asyncio, in one thread.

libzmq's own bound, ZMQ_MAXMSGSIZE, applies to each frame of a message, and libzmq queues a multipart
message whole before the application sees its first part: 3000 parts of 60 kB under a 64 kB limit reached
the application as 180 MB. Here a message is read frame by frame and a peer is disconnected (as libzmq
does past ZMQ_MAXMSGSIZE) as soon as it breaks one of the bounds: MAX_MESSAGE bytes on the wire per
message, its handshake and each message within TIMEOUT s of connecting or of the previous reply, at most
MAX_CONNECTIONS connections per socket, or the protocol. Any libzmq REQ, DEALER, SUB or XSUB connects.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import struct
import threading
from collections.abc import Callable
from functools import partial

from ..util.logthrottle import ThrottledWarning

log = logging.getLogger("bt_runtime.interop.zmtp")

MAX_MESSAGE = 64 << 10  # bytes on the wire per message, frame headers included
TIMEOUT = 10.0  # s for the handshake, and for each message after the handshake or the previous reply
MAX_CONNECTIONS = 16  # per socket; more are closed at once

MORE, LONG, COMMAND = 1, 2, 4
GREETING = b"\xff" + bytes(8) + b"\x7f" + b"\x03\x00" + b"NULL".ljust(20, b"\0") + b"\0" + bytes(31)
PEERS = {b"REP": (b"REQ", b"DEALER"), b"PUB": (b"SUB", b"XSUB")}


class ProtocolError(Exception):
    """The peer broke ZMTP or a bound: it is disconnected."""


Answer = Callable[[list[bytes]], list[bytes]]


class ZmtpServer:
    """Sockets bound with `bind` (each when called, so a port in use is an OSError then), served from a
    thread once `start` is called. A REP socket answers each request's parts with `answer(parts)`; a PUB
    socket sends what `publish` is given to every subscriber (which filter by topic themselves, as libzmq's
    SUB sockets do) and drops what they send."""

    def __init__(self, answer: Answer):
        self.answer = answer
        self._loop = asyncio.new_event_loop()
        self._servers: list[asyncio.base_events.Server] = []
        self._peers: list[set[asyncio.StreamWriter]] = []  # each socket's connections
        self._subscribers: set[asyncio.StreamWriter] = set()  # the PUB sockets' peers past their handshake
        self._thread = threading.Thread(target=self._loop.run_forever, name="zmtp", daemon=True)
        self._refused = ThrottledWarning(log)

    def bind(self, host: str, port: int, kind: str) -> None:
        """Listen on host:port (its first address) as a "REP" or "PUB" socket."""
        family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(address)
            sock.listen()
        except OSError:
            sock.close()
            raise
        peers: set[asyncio.StreamWriter] = set()
        server = asyncio.start_server(partial(self._connection, kind.encode(), port, peers), sock=sock)
        self._servers.append(self._loop.run_until_complete(server))
        self._peers.append(peers)

    def start(self) -> None:
        self._thread.start()

    def publish(self, parts: list[bytes]) -> None:
        """Send one message to every subscriber (from any thread); one that has not taken the last
        MAX_MESSAGE * 16 bytes misses it, as a libzmq PUB drops at its high-water mark."""
        if self._thread.is_alive():
            data = b"".join(_frame(MORE if i < len(parts) - 1 else 0, part) for i, part in enumerate(parts))
            self._loop.call_soon_threadsafe(self._send, data)

    def _send(self, data: bytes) -> None:
        for writer in self._subscribers:
            if writer.transport.get_write_buffer_size() < MAX_MESSAGE * 16:
                writer.write(data)

    def close(self) -> None:
        """Stop serving, close every connection and free the ports."""
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join()
        for server in self._servers:
            server.close()
        for writer in (writer for peers in self._peers for writer in peers):
            writer.close()  # its connection's task then reads the end of the stream and returns
        self._loop.run_until_complete(_finish(asyncio.all_tasks(self._loop)))
        self._loop.close()

    async def _connection(self, kind: bytes, port: int, peers: set[asyncio.StreamWriter],
                          reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if len(peers) >= MAX_CONNECTIONS:
            self._refused(str(port), f"port {port} already has {MAX_CONNECTIONS} connections: closed a new one")
            writer.close()
            return
        peers.add(writer)
        try:
            await asyncio.wait_for(_handshake(kind, reader, writer), TIMEOUT)
            if kind == b"PUB":
                self._subscribers.add(writer)
            while True:
                message = await asyncio.wait_for(_message(reader, writer), TIMEOUT)
                if kind == b"REP":
                    await asyncio.wait_for(self._reply(message, writer), TIMEOUT)
        except (ProtocolError, asyncio.IncompleteReadError, asyncio.TimeoutError, OSError) as exc:
            log.debug("ZMTP peer %s disconnected: %s", writer.get_extra_info("peername"), exc or type(exc).__name__)
        finally:
            peers.discard(writer)
            self._subscribers.discard(writer)
            writer.close()

    async def _reply(self, message: list[bytes], writer: asyncio.StreamWriter) -> None:
        """The envelope (the parts up to the empty delimiter a REQ socket sends), then the answer."""
        if b"" not in message:
            raise ProtocolError("a request without its envelope's delimiter")
        cut = message.index(b"") + 1
        parts = message[:cut] + self.answer(message[cut:])
        writer.write(b"".join(_frame(MORE if i < len(parts) - 1 else 0, part) for i, part in enumerate(parts)))
        await writer.drain()


async def _finish(tasks: set[asyncio.Task[None]]) -> None:
    await asyncio.gather(*tasks, return_exceptions=True)


def _frame(flags: int, body: bytes) -> bytes:
    if len(body) > 255:
        return bytes([flags | LONG]) + struct.pack(">Q", len(body)) + body
    return bytes([flags, len(body)]) + body


async def _read_frame(reader: asyncio.StreamReader, budget: int) -> tuple[int, bytes, int]:
    """(flags, body, bytes on the wire) of the next frame, refused once it would pass `budget` bytes."""
    flags = (await reader.readexactly(1))[0]
    if flags & ~(MORE | LONG | COMMAND):
        raise ProtocolError(f"frame flags {flags:#x}")
    size_field = await reader.readexactly(8 if flags & LONG else 1)
    size = int.from_bytes(size_field, "big")
    wire = 1 + len(size_field) + size
    if wire > budget:
        raise ProtocolError(f"a message of over {MAX_MESSAGE} bytes")
    return flags, await reader.readexactly(size), wire


def _command(body: bytes) -> tuple[bytes, bytes]:
    """(name, data) of a command's body."""
    if not body or len(body) < 1 + body[0]:
        raise ProtocolError("a malformed command")
    return body[1:1 + body[0]], body[1 + body[0]:]


async def _handshake(kind: bytes, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    """Greetings, then READY commands both ways; the peer's socket type must match `kind`."""
    writer.write(GREETING)
    greeting = await reader.readexactly(len(GREETING))
    if greeting[0] != 0xFF or greeting[9] != 0x7F or greeting[10] < 3 or greeting[12:32] != GREETING[12:32]:
        raise ProtocolError("not a ZMTP 3 peer with NULL security")
    body = b"\x05READY" + _property(b"Socket-Type", kind)
    writer.write(bytes([COMMAND, len(body)]) + body)
    flags, body, _ = await _read_frame(reader, MAX_MESSAGE)
    name, data = _command(body) if flags & COMMAND else (b"", b"")
    if name != b"READY" or _properties(data).get(b"socket-type") not in PEERS[kind]:
        raise ProtocolError(f"not a READY from a {' or '.join(p.decode() for p in PEERS[kind])} socket")


def _property(name: bytes, value: bytes) -> bytes:
    return bytes([len(name)]) + name + struct.pack(">I", len(value)) + value


def _properties(data: bytes) -> dict[bytes, bytes]:
    """A READY's metadata, names lower-cased."""
    out, i = {}, 0
    while i < len(data):
        end = i + 1 + data[i]
        if end + 4 > len(data):
            raise ProtocolError("malformed READY metadata")
        (size,) = struct.unpack_from(">I", data, end)
        out[data[i + 1:end].lower()] = data[end + 4:end + 4 + size]
        i = end + 4 + size
    if i != len(data):
        raise ProtocolError("malformed READY metadata")
    return out


async def _message(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> list[bytes]:
    """The parts of the next message, answering the PINGs (libzmq's heartbeats) met before it."""
    parts: list[bytes] = []
    budget = MAX_MESSAGE
    while True:
        flags, body, wire = await _read_frame(reader, budget)
        budget -= wire
        if flags & COMMAND:
            name, data = _command(body)
            if parts or name != b"PING":
                raise ProtocolError("a command other than PING, or inside a message")
            writer.write(_frame(COMMAND, b"\x04PONG" + data[2:18]))  # the PING's context, after its TTL
            continue
        parts.append(body)
        if not flags & MORE:
            return parts
