"""Everything that listens listens on loopback unless asked (red-team G1: `run --groot2` bound every interface):
each command is run as a process and its listening sockets are read from /proc (TCP in LISTEN, every UDP
socket), then the process is killed."""

from __future__ import annotations

import ipaddress
import os
import struct
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from tests.bus.bus_fakes import free_port
from tests.interop.groot2_client import free_port_pair

ROOT = Path(__file__).resolve().parents[2]
LISTEN = "0A"  # TCP state in /proc/net/tcp
BUS = ("--prefix", f"test/listening-{uuid.uuid4().hex[:8]}")  # its own keys; the default endpoints
LONG_TREE = "version: 1\nname: long\nroot: {Wait: {seconds: 120}}\n"


def listening(pid: int) -> set[tuple[str, ipaddress.IPv4Address | ipaddress.IPv6Address, int]]:
    """(protocol, address, port) of the TCP sockets `pid` listens on and of its UDP sockets."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = set()
    for table in ("tcp", "tcp6", "udp", "udp6"):
        with open(f"/proc/{pid}/net/{table}") as f:
            for row in f.readlines()[1:]:
                cols = row.split()
                if cols[9] in inodes and (table.startswith("udp") or cols[3] == LISTEN):
                    address, port = cols[1].split(":")
                    raw = bytes.fromhex(address)  # 32-bit words in host order
                    words = len(raw) // 4
                    ip = ipaddress.ip_address(struct.pack(f">{words}I", *struct.unpack(f"={words}I", raw)))
                    found.add((table.rstrip("6"), getattr(ip, "ipv4_mapped", None) or ip, int(port, 16)))
    return found


def sockets_of(args: list[str], ports: set[int], cwd: Path, at_least: int = 1):
    """The listening sockets of `bt-runtime ARGS` once `ports` (and `at_least` sockets) are open and the
    set has stayed the same for half a second; the process is then interrupted."""
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", *args], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline, found, since = time.monotonic() + 60, set(), None
        while time.monotonic() < deadline and proc.poll() is None:
            now = listening(proc.pid)
            if now != found:
                found, since = now, time.monotonic()
            elif ports <= {port for _, _, port in found} and len(found) >= at_least and time.monotonic() - since > 0.5:
                return found
            time.sleep(0.1)
        proc.kill()
        _, err = proc.communicate(timeout=30)
        if "xarm-emulator" in args and "cannot listen on" in err:
            pytest.skip(f"the emulated xArm needs its ports (root or CAP_NET_BIND_SERVICE, 502 free): {err.strip()}")
        pytest.fail(f"bt-runtime {' '.join(args)} did not open {sorted(ports)} (rc {proc.returncode}): {err[-2000:]}")
    finally:
        if proc.poll() is None:   # only its sockets were wanted (SIGINT may be ignored: a background job's)
            proc.kill()
            proc.communicate()


def assert_loopback(found) -> None:
    assert found and all(ip.is_loopback for _, ip, _ in found), sorted(found)


@pytest.fixture
def long_tree(tmp_path):
    (tmp_path / "long.yaml").write_text(LONG_TREE)
    return tmp_path


@pytest.mark.slow
def test_run_groot2_listens_on_loopback_only(long_tree):
    port = free_port_pair()
    found = sockets_of(["run", "long.yaml", "--robot", "none", "--realtime", "--groot2", str(port)],
                       {port, port + 1}, long_tree)
    assert found == {("tcp", ipaddress.ip_address("127.0.0.1"), p) for p in (port, port + 1)}


def test_run_groot2_listen_serves_where_asked(long_tree):
    port = free_port_pair()
    found = sockets_of(["run", "long.yaml", "--robot", "none", "--realtime", "--groot2", str(port),
                        "--groot2-listen", "127.0.0.3"], {port, port + 1}, long_tree)
    assert found == {("tcp", ipaddress.ip_address("127.0.0.3"), p) for p in (port, port + 1)}


@pytest.mark.parametrize("address, says", [("bogus.invalid", "bogus.invalid"),
                                           ("192.0.2.1", "Cannot assign requested address")])
def test_run_groot2_listen_on_an_address_it_cannot_have_is_one_message(long_tree, address, says):
    port = free_port_pair()
    proc = subprocess.run([sys.executable, "-m", "bt_runtime", "run", "long.yaml", "--robot", "none",
                           "--groot2", str(port), "--groot2-listen", address], cwd=long_tree,
                          capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"--groot2 {port}: cannot listen on {address}:{port}" in proc.stderr and says in proc.stderr


def test_view_listens_on_loopback_only(tmp_path):
    port = free_port()
    found = sockets_of(["view", "--port", str(port), *BUS], {port}, tmp_path, at_least=2)  # and the bus
    assert_loopback(found)


@pytest.mark.parametrize("args", [["run", "long.yaml", "--robot", "none", "--realtime", "--publish", *BUS],
                                  ["monitor", "--plain", *BUS]], ids=["run-publish", "monitor"])
def test_bus_sessions_listen_on_loopback_only(long_tree, args):
    assert_loopback(sockets_of(args, set(), long_tree))


@pytest.mark.slow
def test_serve_driver_sim_listens_on_loopback_only(tmp_path):
    assert_loopback(sockets_of(["serve", "driver", "--robot", "sim", *BUS], set(), tmp_path))


@pytest.mark.slow
def test_xarm_emulator_listens_on_loopback_only(tmp_path):
    found = sockets_of(["xarm-emulator"], {502, 30001, 30002, 30003}, tmp_path, at_least=4)
    assert found == {("tcp", ipaddress.ip_address("127.0.0.1"), p) for p in (502, 30001, 30002, 30003)}


@pytest.mark.slow
def test_replay_view_listens_on_loopback_only(tmp_path):
    (tmp_path / "short.yaml").write_text("version: 1\nname: short\nroot: Success\n")
    subprocess.run([sys.executable, "-m", "bt_runtime", "run", "short.yaml", "--robot", "none", "--log", "run.jsonl"],
                   cwd=tmp_path, check=True, capture_output=True, timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    port = free_port()
    found = sockets_of(["replay", "run.jsonl", "--view", "--port", str(port)], {port}, tmp_path)
    assert found == {("tcp", ipaddress.ip_address("127.0.0.1"), port)}
