"""The channel over zenoh on loopback (two sessions, no multicast) and `bt-runtime hri` answering a tree."""

import subprocess
import sys
import threading

import pytest
from hri_helpers import build
from py_trees.common import Status

from bt_runtime import Runner
from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, BusConfig
from bt_runtime.cli.main import main
from bt_runtime.core.clock import WallClock
from bt_runtime.hri.channel import CONFIRMED, HriChannel
from tests.bus.bus_fakes import free_port, wait_for


@pytest.fixture
def endpoint():
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def runner_bus(endpoint):
    bus = Bus(BusConfig(listen=[endpoint], multicast=False))
    yield bus
    bus.close()


def test_requests_and_answers_cross_two_sessions(runner_bus, endpoint):
    channel = HriChannel(WallClock(), runner_bus)
    with Bus(BusConfig(connect=[endpoint], multicast=False)) as person:
        requests, notices = [], []
        person.subscribe(person.keys.hri_request, requests.append, kind="hri.request")
        person.subscribe(person.keys.hri_response, lambda m: "closed" in m and notices.append(m), kind="hri.response")
        wait_for(lambda: person.query(person.keys.hri_request, kind="reply", timeout=0.5), what="the runner's queryable")
        req = channel.request("Uncork bottle_a", 30, action="uncap:bottle_a")
        got = wait_for(lambda: requests, what="the request")[0]
        assert (got["id"], got["prompt"], got["action"]) == (req.id, "Uncork bottle_a", "uncap:bottle_a")
        [listed] = person.query(person.keys.hri_request, kind="reply")[0]["result"]
        assert listed["id"] == req.id and 29 < listed["left"] <= 30

        person.put(person.keys.hri_response, messages.message("hri.response", id=req.id, answer="confirm", by="Ana"))
        wait_for(lambda: channel.get(req.id).state == CONFIRMED, what="the confirmation")
        assert channel.get(req.id).by == "Ana"
        assert wait_for(lambda: notices, what="the closing notice")[0]["closed"] == "confirmed"


@pytest.mark.slow
def test_hri_confirm_from_another_process_answers_a_running_tree(tmp_path, runner_bus, endpoint, capsys):
    channel = HriChannel(WallClock(), runner_bus)
    tree = build(tmp_path, 'root: {AskHuman: {prompt: Cap the glass, action: "cap:glass", timeout: 30}}\n',
                 {"hri": channel}, channel.clock)
    results = []
    thread = threading.Thread(target=lambda: results.append(Runner(tree, rate=50, time_limit=30).run()))
    thread.start()
    try:
        [req] = wait_for(channel.pending, what="the tree's request")
        bus_options = ["--connect", endpoint, "--no-multicast"]
        assert main(["hri", "list", *bus_options]) == 0
        assert f"{req.id}  Cap the glass  [cap:glass]" in capsys.readouterr().out
        done = subprocess.run([sys.executable, "-m", "bt_runtime", "hri", "confirm", req.id, *bus_options],
                              capture_output=True, text=True, timeout=30)
        assert (done.returncode, done.stdout.strip()) == (0, f"request {req.id} confirmed"), done.stderr
        thread.join(timeout=5)
    finally:
        for pending in channel.pending():  # a failed step above must not leave the tree running
            channel.withdraw(pending.id)
        thread.join(timeout=5)
    assert results[0].status == Status.SUCCESS
    assert channel.get(req.id).by.startswith("terminal on ")

    assert main(["hri", "refuse", req.id, "--reason", "late", *bus_options]) == 2
    assert f"no pending request '{req.id}'" in capsys.readouterr().err
