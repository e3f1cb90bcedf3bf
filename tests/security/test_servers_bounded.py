"""Every server bounds what it reads and survives what it is sent (red-team G2, G3, W2, W3, W5): the Groot2
server (a real libzmq client, and raw ZMTP where a client library would not send it) and the web view."""

from __future__ import annotations

import http.client
import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zmq

from bt_runtime import load_tree
from bt_runtime.interop.groot2 import Groot2Publisher
from bt_runtime.web import ViewServer
from tests.bus.bus_fakes import wait_until
from tests.interop.groot2_client import HEADER, Client, free_port_pair

ROOT = Path(__file__).resolve().parents[2]
TREE = "version: 1\nname: watched\nblackboard: {greeting: hello}\nroot: {Wait: {seconds: 120}}\n"
# ZMTP 3.0 (rfc.zeromq.org/spec/23): signature, version 3.0, mechanism NULL, as-server 0, filler
GREETING = b"\xff" + bytes(8) + b"\x7f" + b"\x03\x00" + b"NULL".ljust(20, b"\0") + bytes(32)


class Unreadable:
    """A blackboard value whose JSON form fails (a plugin's object, a value changing as it is read)."""

    def to_json(self):
        raise RuntimeError("cannot be read now")


@pytest.fixture
def groot2(tmp_path, monkeypatch):
    """(port, publisher) of a Groot2 server of a tree, with the bounds' time shortened to 0.5 s."""
    monkeypatch.setattr("bt_runtime.interop.zmtp.TIMEOUT", 0.5)
    (tmp_path / "t.yaml").write_text(TREE)
    tree = load_tree(tmp_path / "t.yaml")
    port = free_port_pair()
    publisher = Groot2Publisher(tree, port)
    publisher.start(tree, tree.context)
    yield port, publisher
    publisher.close()


def blackboard_request(names: bytes) -> list[bytes]:
    return [HEADER.pack(2, ord("B"), 7), names]


def answered(port: int) -> bool:
    """A fresh client gets the status (False while nothing answers within 3 s: a server still starting)."""
    client = Client(port, timeout_ms=3000)
    try:
        return client.request(b"S")[0] != b"error"
    except zmq.Again:
        return False
    finally:
        client.close()


def exchange(client: Client, parts: list[bytes]) -> list[bytes]:
    client.socket.send_multipart(parts)
    return client.socket.recv_multipart()


def zmtp_peer(port: int, socket_type: bytes = b"REQ") -> socket.socket:
    """A raw TCP connection that has done the ZMTP handshake with the server."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=3)
    body = b"\x05READY\x0bSocket-Type" + struct.pack(">I", len(socket_type)) + socket_type
    sock.sendall(GREETING + bytes([4, len(body)]) + body)
    received = b""
    while len(received) < 64 + 2 or len(received) < 64 + 2 + received[65]:
        chunk = sock.recv(4096)
        assert chunk, "the server closed the handshake"
        received += chunk
    return sock


def closed_within(sock: socket.socket, seconds: float) -> bool:
    """The server ends the connection within `seconds` (anything it sends first is read and dropped)."""
    sock.settimeout(seconds)
    try:
        while sock.recv(65536):
            pass
        return True
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False


# -- Groot2 ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("names", [b"\xff\xfe", b"watched\xc3", b"\xed\xa0\x80"], ids=["G2", "truncated", "surrogate"])
def test_groot2_request_not_utf8_gets_an_error_and_the_server_goes_on(groot2, names):
    port, _ = groot2
    client = Client(port)
    try:
        assert exchange(client, blackboard_request(names)) == [b"error", b"the blackboard names are not UTF-8"]
        assert client.blackboard("watched") == {"watched": {"greeting": "hello"}}  # same connection
    finally:
        client.close()


def test_groot2_request_that_fails_to_read_the_blackboard_gets_an_error(groot2):
    port, publisher = groot2
    publisher.board.set("/odd", Unreadable())
    client = Client(port)
    try:
        assert exchange(client, blackboard_request(b"watched")) == [
            b"error", b"the request failed: RuntimeError: cannot be read now"]
        publisher.board.set("/odd", 1)
        assert client.blackboard("watched") == {"watched": {"greeting": "hello", "odd": 1}}
    finally:
        client.close()


@pytest.mark.parametrize("parts", [[b"watched;" * 200_000], [b"watched"] * 10_000, [b"w" * 60_000] * 40],
                         ids=["G3-one-part", "many-small-parts", "parts-each-under-64kB"])
def test_groot2_request_over_64_kb_disconnects_its_client(groot2, parts):
    port, _ = groot2
    client = Client(port, timeout_ms=1000)
    try:
        client.socket.send_multipart([HEADER.pack(2, ord("B"), 7), *parts])
        with pytest.raises(zmq.Again):  # no reply: its connection was dropped
            client.socket.recv_multipart()
    finally:
        client.close()
    assert answered(port)


def test_groot2_frame_declaring_a_huge_size_is_refused_before_its_body(groot2):
    port, _ = groot2
    peer = zmtp_peer(port)
    peer.sendall(bytes([1, 0]) + bytes([2]) + struct.pack(">Q", 1 << 62))  # delimiter, then a 4 EB frame
    assert closed_within(peer, 0.3)  # at once, not after the 0.5 s a request may take
    peer.close()
    assert answered(port)


@pytest.mark.parametrize("sent", [
    b"GET / HTTP/1.1\r\n\r\n" + bytes(64),  # not ZMTP
    b"\xff" + bytes(8) + b"\x7f\x02\x00" + bytes(52),  # ZMTP 2
    GREETING[:12] + b"CURVE".ljust(20, b"\0") + bytes(32),  # another mechanism
    GREETING + b"\x04\x0a\x05READY\x00\x00\x00\x00",  # a property name longer than the command
    GREETING + b"\x04\x19\x05READY\x0bSocket-Type\x00\x00\x00\x03PUB",  # a PUB may not talk to a REP
    GREETING + b"\x04\x06\x05HELLO",  # not READY
], ids=["http", "zmtp2", "curve", "bad-metadata", "pub", "hello"])
def test_groot2_handshake_broken_disconnects_and_the_server_goes_on(groot2, sent):
    port, _ = groot2
    with socket.create_connection(("127.0.0.1", port), timeout=3) as sock:
        sock.sendall(sent)
        assert closed_within(sock, 0.3)
    assert answered(port)


@pytest.mark.parametrize("sent", [
    b"",  # connected, says nothing
    GREETING[:30],  # half a greeting
    b"\x01\x00\x00\x20" + b"x" * 10,  # a request, its last frame 32 bytes long: 10 sent
], ids=["silent", "half-greeting", "half-request"])
def test_groot2_idle_or_half_sent_connection_is_closed_after_the_timeout(groot2, sent):
    port, _ = groot2
    sock = zmtp_peer(port) if sent.startswith(b"\x01") else socket.create_connection(("127.0.0.1", port), timeout=3)
    sock.sendall(sent)
    assert not closed_within(sock, 0.3) and closed_within(sock, 1.0)
    sock.close()
    assert answered(port)


def test_groot2_request_trickled_in_ends_at_its_deadline(groot2):
    port, _ = groot2
    sock = zmtp_peer(port)
    start = time.monotonic()
    try:
        for byte in b"\x01\x00\x01\x40" + b"x" * 60:  # a byte every 0.05 s: 3 s for the request
            sock.sendall(bytes([byte]))
            time.sleep(0.05)
    except (BrokenPipeError, ConnectionResetError):
        pass
    assert closed_within(sock, 1.0) and time.monotonic() - start < 1.5
    sock.close()


def test_groot2_connections_past_the_cap_are_closed_at_once(groot2, monkeypatch):
    port, _ = groot2
    monkeypatch.setattr("bt_runtime.interop.zmtp.MAX_CONNECTIONS", 4)
    monkeypatch.setattr("bt_runtime.interop.zmtp.TIMEOUT", 10.0)   # the held ones outlast the checks on a loaded machine
    held = [zmtp_peer(port) for _ in range(4)]             # each one taken in by the server
    extra = [socket.create_connection(("127.0.0.1", port), timeout=3) for _ in range(3)]
    assert all(closed_within(sock, 0.3) for sock in extra)
    assert not any(closed_within(sock, 0.05) for sock in held)
    for sock in held + extra:
        sock.close()
    assert answered(port)


def test_groot2_client_idle_past_the_timeout_is_answered_again(groot2):
    """The server closes an idle connection; libzmq reconnects by itself, and the next request is answered."""
    port, _ = groot2
    client = Client(port)
    try:
        assert client.request(b"S")[0] != b"error"
        time.sleep(1.0)  # twice the timeout
        assert client.blackboard("watched") == {"watched": {"greeting": "hello"}}
    finally:
        client.close()


def test_groot2_heartbeats_are_answered(groot2, monkeypatch):
    """A libzmq client with heartbeats (a PING every 50 ms, the connection dropped after 150 ms without
    traffic) stays connected while it is idle for 0.6 s, within the (here 2 s) timeout."""
    port, _ = groot2
    monkeypatch.setattr("bt_runtime.interop.zmtp.TIMEOUT", 2.0)
    context = zmq.Context()
    sock = context.socket(zmq.REQ)
    for option, value in ((zmq.LINGER, 0), (zmq.RCVTIMEO, 2000), (zmq.HEARTBEAT_IVL, 50),
                          (zmq.HEARTBEAT_TIMEOUT, 150)):
        sock.setsockopt(option, value)
    disconnects = sock.get_monitor_socket(zmq.EVENT_DISCONNECTED)
    sock.connect(f"tcp://127.0.0.1:{port}")
    try:
        for _ in range(2):
            sock.send_multipart([HEADER.pack(2, ord("S"), 1)])
            assert len(sock.recv_multipart()) == 2
            time.sleep(0.6)
        assert not disconnects.poll(0)
    finally:
        sock.disable_monitor()
        disconnects.close(0)
        sock.close()
        context.term()


@pytest.mark.slow
def test_run_groot2_memory_stays_flat_under_64_mb_requests(tmp_path):
    """Red-team G3: one 300 MB request took the runner from 198 MB to 4.9 GB; here 64 MB, as one part and as
    parts of 60 kB each (under any per-frame limit), must not raise the runner's peak memory by 16 MB."""
    (tmp_path / "t.yaml").write_text(TREE)
    port = free_port_pair()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", "t.yaml", "--robot", "none", "--realtime",
                             "--groot2", str(port)], cwd=tmp_path, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline = time.monotonic() + 60
        while not answered(port) and time.monotonic() < deadline:
            time.sleep(0.2)
        peak = peak_rss_mb(proc.pid)
        for parts in ([b"x" * (64 << 20)], [b"x" * 60_000] * 1100):
            client = Client(port, timeout_ms=1000)
            client.socket.send_multipart([HEADER.pack(2, ord("B"), 7), *parts])
            with pytest.raises(zmq.Again):
                client.socket.recv_multipart()
            client.close()
        assert answered(port)
        assert peak_rss_mb(proc.pid) - peak < 16
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "Traceback" not in err


def peak_rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM:")) / 1024


# -- the web view ----------------------------------------------------------------------------------------------
@pytest.fixture
def view(monkeypatch):
    """A view answering human requests (the answers are listed), with the bounds' time shortened to 0.5 s."""
    monkeypatch.setattr("bt_runtime.web.server.TIMEOUT", 0.5)
    answers: list = []
    server = ViewServer(0, allow_hri=True, answer=lambda *a: answers.append(a)).start()
    server.answers = answers
    yield server
    server.close()


def post_head(server: ViewServer, length: str, extra: str = "") -> bytes:
    page = f"http://127.0.0.1:{server.port}"
    return (f"POST /hri HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\nOrigin: {page}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {length}\r\n{extra}\r\n").encode()


def status_of(sock: socket.socket, seconds: float = 2.0) -> int | None:
    """The status of the reply on `sock`, None if none comes within `seconds`."""
    sock.settimeout(seconds)
    try:
        line = sock.recv(65536).split(b"\r\n", 1)[0]
    except TimeoutError:
        return None
    return int(line.split()[1]) if line else None


def view_threads() -> int:
    return sum("process_request_thread" in t.name for t in threading.enumerate())


def get_ok(server: ViewServer) -> bool:
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=3)
    try:
        conn.request("GET", "/style.css")
        return conn.getresponse().status == 200
    finally:
        conn.close()


def test_view_content_length_minus_one_is_refused_without_reading_the_body(view):
    """Red-team W2: `Content-Length: -1` read the body to its end (400 MB: the view grew by 410 MB)."""
    with socket.create_connection(("127.0.0.1", view.port), timeout=3) as sock:
        sock.sendall(post_head(view, "-1") + b"A" * (1 << 20))  # and the connection stays open
        assert status_of(sock) == 411
        assert closed_within(sock, 1.0)
    assert view.answers == []


ANSWER = json.dumps({"id": "q1", "answer": "confirm"}).encode()


@pytest.mark.parametrize("length, extra, status", [
    ("100000", "", 413),  # more than an answer may be: today's first 4096 bytes were taken as the answer
    (f"+{len(ANSWER)}", "", 411), (f"{len(ANSWER) // 10}_{len(ANSWER) % 10}", "", 411),  # int() reads both
    (str(len(ANSWER)), f"Content-Length: {len(ANSWER)}\r\n", 411),  # twice
], ids=["over-4096", "plus-sign", "underscore", "twice"])
def test_view_content_length_that_is_not_one_plain_number_up_to_4096_is_refused(view, length, extra, status):
    with socket.create_connection(("127.0.0.1", view.port), timeout=3) as sock:
        sock.sendall(post_head(view, length, extra) + ANSWER.ljust(5000))
        assert status_of(sock) == status
    assert view.answers == []


def test_view_answer_with_its_exact_length_is_taken(view):
    with socket.create_connection(("127.0.0.1", view.port), timeout=3) as sock:
        sock.sendall(post_head(view, str(len(ANSWER))) + ANSWER)
        assert status_of(sock) == 200
    assert view.answers == [("q1", "confirm")]


def test_view_half_sent_requests_are_closed_after_the_timeout(view):
    """Red-team W3: 200 connections that sent half a request held 200 threads, and never timed out."""
    sockets = []
    for i in range(200):
        sock = socket.create_connection(("127.0.0.1", view.port), timeout=3)
        sock.sendall(b"GET / HTTP/1.1\r\nHost: 127.0" if i % 2 else post_head(view, "30") + b"{")
        sockets.append(sock)
    time.sleep(0.2)
    assert view_threads() <= 64  # the cap
    assert all(closed_within(sock, 2.0) for sock in sockets)
    for sock in sockets:
        sock.close()
    assert get_ok(view)


def test_view_request_trickled_in_ends_at_its_deadline(view):
    with socket.create_connection(("127.0.0.1", view.port), timeout=3) as sock:
        start = time.monotonic()
        try:
            for byte in b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n":  # a byte every 0.05 s: 1.8 s for the request
                sock.sendall(bytes([byte]))
                time.sleep(0.05)
        except (BrokenPipeError, ConnectionResetError):
            pass
        assert closed_within(sock, 1.0) and time.monotonic() - start < 1.5


def test_view_idle_keep_alive_connection_is_closed(view):
    with socket.create_connection(("127.0.0.1", view.port), timeout=3) as sock:
        sock.sendall(f"GET /style.css HTTP/1.1\r\nHost: 127.0.0.1:{view.port}\r\n\r\n".encode())
        assert status_of(sock) == 200
        assert closed_within(sock, 1.5)


def test_view_connections_past_the_cap_are_closed_at_once(monkeypatch):
    monkeypatch.setattr("bt_runtime.web.server.TIMEOUT", 10.0)   # the held ones outlast the checks
    monkeypatch.setattr("bt_runtime.web.server.MAX_CONNECTIONS", 8)
    capped = ViewServer(0).start()
    try:
        held = [socket.create_connection(("127.0.0.1", capped.port), timeout=3) for _ in range(8)]
        assert wait_until(lambda: view_threads() == 8), view_threads()   # each one taken in by the server
        extra = [socket.create_connection(("127.0.0.1", capped.port), timeout=3) for _ in range(4)]
        assert all(closed_within(sock, 0.3) for sock in extra)
        assert view_threads() == 8
        for sock in held + extra:
            sock.close()
        assert wait_until(lambda: view_threads() == 0), view_threads()
        assert get_ok(capped)
    finally:
        capped.close()


def reset_after(port: int, data: bytes) -> None:
    """Send `data`, then reset the connection (SO_LINGER 0) without reading anything."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=3)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    sock.sendall(data)
    sock.close()


def test_a_client_that_goes_away_early_prints_nothing(view, groot2, capfd):
    """Red-team W5: a client that closed before the reply left a BrokenPipeError traceback on the view's stderr."""
    port, _ = groot2
    for _ in range(20):
        reset_after(view.port, f"GET /app.js HTTP/1.1\r\nHost: 127.0.0.1:{view.port}\r\n\r\n".encode())
        reset_after(view.port, post_head(view, str(len(ANSWER))) + ANSWER)
        reset_after(port, GREETING)
    time.sleep(0.3)
    assert get_ok(view) and answered(port)
    assert "Traceback" not in capfd.readouterr().err
