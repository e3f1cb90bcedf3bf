"""The fault matrix of docs/faults.md as tests: each fault injected by bench/faults.py into a remote run
against `serve driver --sim`, with the bounds its table row must keep (the goal: the arm at rest, or the
tree told, within 0.5 s)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import faults  # noqa: E402

CHECKS = {
    "runner killed": lambda r: r["rest"] is not None and r["rest"] < 0.5,
    "runner frozen": lambda r: r["rest"] is not None and r["rest"] < 0.5,  # the lease (0.3 s), then the emergency stop
    # zenoh sees the closed link at once (driver gone) or the state goes stale (0.4 s): driver silent
    "bus link lost": lambda r: r["rest"] < 0.5 and r["react"] < 0.5 and "driver " in r["cause"],
    "driver killed": lambda r: r["react"] < 0.5 and "driver gone" in r["cause"],
    "driver frozen": lambda r: r["react"] < 0.5 and "driver silent" in r["cause"],
    "hostile messages": lambda r: r["moving"] and r["code"] == 130 and r["gap"] < 0.3 and all(
        "refused: the arm is leased by" in r["refused"][i] for i in (0, 2)) and all(
        "read only from the lease holder" in r["refused"][i] for i in (1, 3)),
    "full disk": (full_disk := lambda r: r["rest"] is not None and r["rest"] < 0.5 and r["code"] == 2
                  and "File too large" in r["summary"]),
    "full disk at a turn": full_disk,   # the tree halted as the next move starts: that move must not go on
    "corrupt model": lambda r: not r["moved"] and r["code"] == 1 and "not a model file" in r["cause"],
    "camera gone": lambda r: r["rest"] < 1.0 and r["cause"] == "ObjectVisible failed",  # max_age 0.3 s, then the stop
    "person silent": lambda r: r["rest"] < 0.5 and "no answer within 1.5 s" in r["cause"],
}
ENDED = {"bus link lost", "driver killed", "driver frozen", "hostile messages", "corrupt model", "camera gone",
         "person silent"}


# each row starts a driver, a runner and the bus in processes of their own (10-20 s a row): `make test` runs
# them; the fast set has their in-process counterparts (test_bus_remote.py, test_watchdog_brake.py,
# test_bus_lease.py: the holder's session ending or its heartbeats stopping, a dead or silent driver, the
# commands of others than the lease holder)
@pytest.mark.slow
@pytest.mark.parametrize("name", faults.FAULTS)
def test_fault(name):
    got = faults.measure(name)
    assert CHECKS[name](got), got
    if name in ENDED:
        assert got["end"], f"{name}: the flight log has no end record"
        assert got["code"] != 0
