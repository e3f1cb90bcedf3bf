"""Groot2's monitoring protocol, checked with a client written from BT.CPP's groot2_protocol.h over real
ZeroMQ sockets on 127.0.0.1 while a real tree ticks."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest
from groot2_client import Client, free_port_pair

from bt_runtime import load_tree
from bt_runtime.interop.groot2 import Groot2Publisher
from bt_runtime.util.errors import UserError

TREE = """version: 1
name: watched
blackboard: {greeting: hello}
root:
  Sequence:
    name: top
    children:
      - SubTree: {ref: COPY, value: "{greeting}", target: "{copied}"}
      - Wait: {name: pause, seconds: 0.1}
      - Fallback:
          children: [Failure, Success]
subtrees:
  COPY:
    ports: {value: {required: true}, target: {required: true}}
    root:
      Sequence:
        name: copy
        children:
          - SetBlackboard: {key: target, value: "{value}"}
          - SetBlackboard: {key: scratch, value: 5}
"""


@pytest.fixture
def tree(tmp_path):
    path = tmp_path / "watched.yaml"
    path.write_text(TREE)
    return load_tree(path)


@pytest.fixture
def served(tree):
    port = free_port_pair()
    publisher = Groot2Publisher(tree, port, host="127.0.0.1")
    publisher.start(tree, tree.context)
    client = Client(port)
    yield tree, publisher, client
    client.close()
    publisher.close()


def uid_of(xml_text: str, name: str) -> int:
    element = next(e for e in ET.fromstring(xml_text).iter() if e.get("name") == name)
    return int(element.get("_uid"))


def test_full_tree_has_one_behaviour_tree_per_instance_and_every_uid(served):
    tree, publisher, client = served
    root = ET.fromstring(client.full_tree())
    assert root.get("BTCPP_format") == "4"
    trees = root.findall("BehaviorTree")
    assert [(t.get("ID"), t.get("_fullpath")) for t in trees] == [("watched", ""), ("COPY", "COPY#1")]
    subtree = trees[0].find(".//SubTree")
    assert subtree.get("ID") == "COPY" and subtree.get("_fullpath") == "COPY#1"
    assert len(subtree) == 0  # the instance's nodes are in its own <BehaviorTree>
    uids = sorted(int(e.get("_uid")) for e in root.iter() if e.get("_uid"))
    assert uids == sorted(client.status()) == list(range(1, len(publisher.nodes) + 1))
    assert trees[0].find(".//Sleep").get("msec") == "100"  # BT.CPP's built-in for Wait
    assert root.find("TreeNodesModel/SubTree[@ID='COPY']") is not None


def test_status_follows_the_ticks(served):
    tree, publisher, client = served
    xml_text = client.full_tree()
    pause, top, copy = (uid_of(xml_text, n) for n in ("pause", "top", "copy"))
    assert set(client.status().values()) == {0}  # idle before the first tick
    tree.tick()
    publisher.tick(tree, 1, 0.0)
    status = client.status()
    assert (status[pause], status[top], status[copy]) == (1, 1, 2)  # running, running, success
    fallback = next(int(e.get("_uid")) for e in ET.fromstring(xml_text).iter() if e.tag == "ReactiveFallback")
    assert status[fallback] == 0  # not ticked yet
    tree.context.clock.wait(0.2)
    tree.tick()
    publisher.tick(tree, 2, 0.2)
    status = client.status()
    assert (status[pause], status[top], status[fallback]) == (2, 2, 2)
    tree.root.stop()  # a halt resets every node: Groot2 shows "idle, was <status>"
    publisher.tick(tree, 3, 0.2)
    assert client.status()[top] == 12


def test_blackboards_of_the_main_tree_and_of_an_instance(served):
    tree, publisher, client = served
    tree.tick()
    publisher.tick(tree, 1, 0.0)
    boards = client.blackboard("watched", "COPY#1", "nosuch")
    assert boards["watched"] == {"greeting": "hello", "copied": "hello"}
    assert boards["COPY#1"] == {"value": "hello", "target": "hello", "scratch": 5}


def test_hooks_and_bad_requests_get_error_replies(served):
    _, _, client = served
    assert client.request(b"I", b'{"uid": 1}')[:1] == [b"error"]
    assert client.request(b"D")[1] == b"[]"
    assert len(client.request(b"A")) == 1  # removing all hooks: nothing to remove
    assert client.request(b"S", header=b"abc") == [b"error", b"wrong request header"]
    assert client.request(b"B")[0] == b"error"  # a blackboard request without names


def test_a_port_in_use_is_a_user_error(tree):
    port = free_port_pair()
    first = Groot2Publisher(tree, port, host="127.0.0.1")
    try:
        with pytest.raises(UserError, match=f"--groot2 {port}: cannot listen"):
            Groot2Publisher(tree, port, host="127.0.0.1")
    finally:
        first.close()


@pytest.mark.slow
def test_run_groot2_serves_the_running_tree(tmp_path):
    path = tmp_path / "slow.yaml"
    path.write_text("version: 1\nroot: {Sequence: {children: [Success, {Wait: {name: slow, seconds: 30}}]}}\n")
    port = free_port_pair()
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "run", str(path), "--robot", "none", "--realtime",
                             "--groot2", str(port)], stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    client = Client(port, timeout_ms=10000)
    try:
        deadline = time.monotonic() + 20
        while True:
            status = client.status()
            slow = uid_of(client.full_tree(), "slow")
            if status[slow] == 1 or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        assert status[slow] == 1  # the Wait is running, seen from another process
    finally:
        client.close()
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "Traceback" not in err
    assert f"serving slow to Groot2 on 127.0.0.1 port {port}" in err
