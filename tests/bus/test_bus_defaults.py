"""The bus by default stays on this machine (the red-team sweep's D17: `serve driver` listened on every
interface and joined multicast scouting): loopback listeners only, no scouting, and peers still meet."""

from __future__ import annotations

import os
import time
import uuid

from bus_fakes import wait_until

from bt_runtime.bus import messages
from bt_runtime.bus.session import LOCAL_HUB, Bus, BusConfig

LISTEN = "0A"  # TCP state LISTEN in /proc/net/tcp


def listening_addresses() -> set[str]:
    """Local addresses (hex ip:port as /proc/net/tcp{,6} writes them) of this process's listening sockets."""
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            link = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for row in f.readlines()[1:]:
                cols = row.split()
                if cols[3] == LISTEN and cols[9] in inodes:
                    found.add(cols[1])
    return found


def test_by_default_no_scouting_and_loopback_listeners_only():
    conf = BusConfig().zenoh_config()
    assert conf.get_json("scouting/multicast/enabled") == "false"
    assert conf.get_json("listen/endpoints") == f'["{LOCAL_HUB}","tcp/127.0.0.1:0"]'
    with_endpoints = BusConfig(connect=["tcp/10.0.0.2:7447"]).zenoh_config()
    assert with_endpoints.get_json("scouting/multicast/enabled") == "false"
    assert BusConfig(connect=["tcp/10.0.0.2:7447"], multicast=True).zenoh_config().get_json(
        "scouting/multicast/enabled") == "true"


def test_default_sessions_meet_on_loopback_and_listen_nowhere_else():
    before = listening_addresses()
    prefix = f"test/defaults-{uuid.uuid4().hex[:8]}"
    with Bus(BusConfig(prefix=prefix)) as a, Bus(BusConfig(prefix=prefix)) as b:
        opened = listening_addresses() - before
        assert opened, "the sessions listen somewhere"
        loopback_v4 = {addr for addr in opened if addr.startswith("0100007F:")}
        assert opened == loopback_v4, opened  # 127.0.0.1 only: no 0.0.0.0, no [::]
        got: list[dict] = []
        b.subscribe(b.keys.heartbeat, got.append)
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            a.put(a.keys.heartbeat, messages.message("heartbeat", client="x", time=1.0))
            time.sleep(0.1)
        assert wait_until(lambda: got, 1.0)
