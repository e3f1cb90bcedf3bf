"""Groot2's breakpoints on a `run --publish --debug --groot2` process, with the client written from BT.CPP's
groot2_protocol.h over real ZeroMQ sockets: hooks inserted, listed and removed, BREAKPOINT_REACHED on the
PUB socket, BREAKPOINT_UNLOCK going on, what bt-runtime does not do refused."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import zmq
from groot2_client import HEADER, Client, free_port_pair

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "bus"))
from bus_fakes import free_port, loopback  # noqa: E402

from bt_runtime.bus.session import Bus  # noqa: E402
from bt_runtime.cli.debug import send  # noqa: E402

TREE = """version: 1
name: waits
root:
  Sequence:
    name: job
    children:
      - Wait: {name: first, seconds: 0.1}
      - Wait: {name: second, seconds: 0.1}
      - Wait: {name: third, seconds: 0.1}
"""


def hook(uid: int, **fields) -> bytes:
    return json.dumps({"enabled": True, "uid": uid, "mode": 0, "once": False, "desired_status": "SKIPPED",
                       "position": 0, **fields}).encode()


def unlock(uid: int, desired: str = "SKIPPED", remove: bool = False) -> bytes:
    return json.dumps({"uid": uid, "desired_status": desired, "position": 0, "remove_when_done": remove}).encode()


def connect(port: int, timeout: float = 60) -> Client:
    """A client once the runner answers (a REQ socket that timed out is replaced)."""
    end = time.monotonic() + timeout
    while True:
        client = Client(port, timeout_ms=1000)
        try:
            client.status()
            return client
        except zmq.Again:
            client.close()
            if time.monotonic() > end:
                raise


@pytest.mark.slow
def test_groot2_sets_lists_reaches_and_unlocks_breakpoints(tmp_path):
    (tmp_path / "waits.yaml").write_text(TREE)
    port = free_port_pair()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", "waits.yaml", "--robot", "none", "--publish",
                             "--debug", "--break", "first", "--groot2", str(port), "--no-multicast",
                             "--listen", f"tcp/127.0.0.1:{free_port()}"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    client = connect(port)
    context = zmq.Context()
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.RCVTIMEO, 10_000)
    sub.setsockopt(zmq.LINGER, 0)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(f"tcp://127.0.0.1:{port + 1}")
    try:
        root = ET.fromstring(client.full_tree())
        uid = {e.get("name"): int(e.get("_uid")) for e in root.iter() if e.get("_uid")}
        # the breakpoint of --break first is Groot2's too, and the tree is paused there
        assert json.loads(client.request(b"D")[1]) == [json.loads(hook(uid["first"]))]
        assert client.status()[uid["first"]] == 0

        assert len(client.request(b"I", hook(uid["third"]))) == 1
        assert client.request(b"I", hook(uid["second"], mode=1)) == [
            b"error", b"bt-runtime does not replace nodes (mode 1): only breakpoints (mode 0)"]
        assert client.request(b"I", hook(uid["second"], position=1))[0] == b"error"
        assert client.request(b"U", unlock(uid["first"], "SUCCESS"))[0] == b"error"  # no forced results
        assert client.request(b"U", unlock(uid["second"])) == [b"error", b"Node ID not found"]  # not paused there
        assert client.request(b"R", json.dumps({"uid": uid["second"], "position": 0}).encode()) == [
            b"error", b"Node ID not found"]
        time.sleep(0.3)  # the subscription reaches the PUB socket

        assert len(client.request(b"U", unlock(uid["first"], remove=True))) == 1
        header, node = sub.recv_multipart()
        protocol, kind, _ = HEADER.unpack(header)
        assert (protocol, bytes([kind]), int(node)) == (2, b"N", uid["third"])  # BREAKPOINT_REACHED
        status = client.status()
        assert (status[uid["first"]], status[uid["second"]], status[uid["third"]]) == (2, 2, 0)
        assert [h["uid"] for h in json.loads(client.request(b"D")[1])] == [uid["third"]]  # first's removed when done

        assert len(client.request(b"A")) == 1  # every hook removed: the tree goes on and finishes
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        assert "waits: SUCCESS (finished)" in err
    finally:
        sub.close(0)
        context.term()
        client.close()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)


MAIN = """version: 1
name: swapped
include: [parts.yaml]
root:
  Sequence:
    name: job
    children:
      - Wait: {name: first, seconds: 0.1}
      - SubTree: {ref: part, name: later}
"""
PARTS = """version: 1
subtrees:
  part:
    root:
      Wait: {name: old_wait, seconds: 0.1}
"""


@pytest.mark.slow
def test_after_a_reload_groot2_gets_a_new_tree_id_and_the_new_nodes(tmp_path):
    (tmp_path / "main.yaml").write_text(MAIN)
    (tmp_path / "parts.yaml").write_text(PARTS)
    port, bus_port = free_port_pair(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", "main.yaml", "--robot", "none", "--publish",
                             "--debug", "--break", "first", "--groot2", str(port), "--no-multicast",
                             "--listen", f"tcp/127.0.0.1:{bus_port}"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    client = connect(port)
    try:
        before = client.request(b"T")
        assert b'name="old_wait"' in before[1]
        (tmp_path / "parts.yaml").write_text(PARTS.replace("old_wait", "new_wait"))
        with Bus(loopback(connect=[bus_port])) as bus:
            send(bus, "swapped", "reload", timeout=10)
            end = time.monotonic() + 10
            while b'name="new_wait"' not in (after := client.request(b"T"))[1] and time.monotonic() < end:
                time.sleep(0.05)
            assert b'name="new_wait"' in after[1] and b'name="old_wait"' not in after[1]
            assert after[0][6:] != before[0][6:]  # a new tree id: Groot2 asks for the tree again
            uid = {e.get("name"): int(e.get("_uid")) for e in ET.fromstring(after[1]).iter() if e.get("_uid")}
            assert len(client.request(b"I", hook(uid["new_wait"]))) == 1  # the new node takes a breakpoint
            send(bus, "swapped", "resume", timeout=10)
            end = time.monotonic() + 10
            while send(bus, "swapped", "state", timeout=10)["paused"] != "job/later/new_wait":
                assert time.monotonic() < end
                time.sleep(0.05)
            assert client.status()[uid["first"]] == 2
            send(bus, "swapped", "clear", timeout=10)
            send(bus, "swapped", "resume", timeout=10)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 0 and "swapped: SUCCESS (finished)" in err, err
    finally:
        client.close()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
