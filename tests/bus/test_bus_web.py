"""The web view: served pages, the read-only default, and the live page in headless Chromium."""

from __future__ import annotations

import http.client
import json
import subprocess
import sys
import time
import urllib.error
import urllib.request

import py_trees
import pytest
from bus_chromium import CHROMIUM, Page
from bus_fakes import free_port, loopback
from py_trees.common import Status

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus
from bt_runtime.core.blackboard import Blackboard
from bt_runtime.observe.status import StatusPublisher, StatusTracker
from bt_runtime.web import ViewServer
from bt_runtime.web import server as web_server

needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package: chromium)")

NODES_JS = "[...document.querySelectorAll('#boxes .node')].map(b => b.dataset.path + '=' + b.dataset.status).join(' ')"


class Gate(py_trees.behaviour.Behaviour):
    """Running until `open` is set, then success (writing the blackboard)."""

    def __init__(self, name: str, board: Blackboard):
        super().__init__(name)
        self.board, self.open = board, False

    def update(self) -> Status:
        self.feedback_message = "waiting for the gate" if not self.open else ""
        if not self.open:
            return Status.RUNNING
        self.board.set("/gate", "open")
        return Status.SUCCESS


def gated_tree():
    board = Blackboard({"object": "red_cube"})
    gate = Gate("wait", board)
    tree = py_trees.trees.BehaviourTree(py_trees.composites.Sequence(
        "job", memory=True, children=[gate, py_trees.behaviours.Success("done")]))
    tree.blackboard = board
    return tree, gate


@pytest.mark.slow
@needs_chromium
def test_live_page_in_chromium_shows_node_statuses_as_they_change_and_answers_a_human_request():
    port = free_port()
    view = subprocess.Popen([sys.executable, "-m", "bt_runtime", "view", "--port", "0", "--allow-hri",
                             "--no-multicast", "--listen", f"tcp/127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = view.stdout.readline()
        assert "tree view on http://127.0.0.1:" in line, (line, view.stderr.read() if view.poll() else "")
        url = line.split(" on ", 1)[1].split(" ", 1)[0]
        with Bus(loopback(connect=[port])) as bus:
            answers: list[dict] = []
            bus.subscribe(bus.keys.hri_response, answers.append, kind="hri.response")
            tree, gate = gated_tree()
            publisher = StatusPublisher(bus, "job")
            publisher.start(tree)
            tree.tick()
            with Page(url) as page:
                running = f"({NODES_JS}) === 'job=RUNNING job/wait=RUNNING job/done=INVALID'"
                end = time.monotonic() + 30   # the first tick's snapshot again until the view's subscription is here
                while True:
                    publisher.tick(tree, 1, 0.02)
                    try:
                        page.wait_for(running, 0.5)
                        break
                    except AssertionError:
                        if time.monotonic() > end:
                            raise
                assert "waiting for the gate" in page.evaluate("document.getElementById('boxes').textContent")
                assert page.evaluate("document.querySelector('#blackboard tr[data-key=\"/object\"] .value')"
                                     ".textContent") == '"red_cube"'
                gate.open = True  # the same page, without a reload, follows the change
                for tick in (2, 3):
                    tree.tick()
                    publisher.tick(tree, tick, 0.02 * tick)
                publisher.stop(tree, tree.root.status)
                page.wait_for(f"({NODES_JS}) === 'job=SUCCESS job/wait=SUCCESS job/done=SUCCESS'")
                page.wait_for("document.getElementById('summary').textContent.includes('(finished)')")
                assert page.evaluate("document.querySelector('#blackboard tr[data-key=\"/gate\"]') !== null")
                position = page.evaluate("document.getElementById('position').textContent")
                count = int(position.split("/")[1])
                assert count >= 3 and position == f"snapshot {count} / {count}"
                # scrubbing back shows the tree as it was (snapshot 0 is from before the first tick)
                page.evaluate("const s = document.getElementById('scrubber'); s.value = 1;"
                              "s.dispatchEvent(new Event('input'))")
                page.wait_for(f"({NODES_JS}) === 'job=RUNNING job/wait=RUNNING job/done=INVALID'")

                bus.put(bus.keys.hri_request, messages.hri_request("q1", "Uncork the bottle?", time.time() + 60))
                page.wait_for("document.querySelector('#requests li[data-id=\"q1\"] button.confirm') !== null")
                page.evaluate("document.querySelector('#requests li[data-id=\"q1\"] button.confirm').click()")
                end = time.monotonic() + 5
                while not answers and time.monotonic() < end:
                    time.sleep(0.05)
                assert answers and answers[0]["id"] == "q1" and answers[0]["answer"] == "confirm"
                page.wait_for("document.querySelector('#requests li[data-id=\"q1\"]') === null")
    finally:
        view.terminate()
        view.communicate(timeout=10)


@pytest.fixture
def server():
    answers: list = []
    srv = ViewServer(0, allow_hri=False, answer=lambda *a: answers.append(a)).start()
    srv.answers = answers
    yield srv
    srv.close()


def _post(url: str, body: dict, headers: dict | None = None) -> int:
    request = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                     headers={"Content-Type": "application/json", **(headers or {})})
    try:
        with urllib.request.urlopen(request, timeout=5) as reply:
            return reply.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_view_is_read_only_by_default_and_bound_to_loopback(server):
    assert server.httpd.server_address[0] == "127.0.0.1"
    with urllib.request.urlopen(server.url, timeout=5) as reply:
        assert reply.status == 200 and b"<title>bt-runtime view</title>" in reply.read()
    for name in ("app.js", "style.css"):
        with urllib.request.urlopen(server.url + name, timeout=5) as reply:
            assert reply.status == 200 and len(reply.read()) > 500
    assert _post(server.url + "hri", {"id": "q1", "answer": "confirm"}) == 403
    assert server.answers == []


def test_view_refuses_foreign_hosts_and_origins():
    answers: list = []
    srv = ViewServer(0, allow_hri=True, answer=lambda *a: answers.append(a)).start()
    try:
        conn = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=5)
        conn.request("GET", "/", headers={"Host": "evil.example:80"})
        assert conn.getresponse().status == 403  # DNS rebinding
        assert _post(srv.url + "hri", {"id": "q1", "answer": "confirm"}, {"Origin": "http://evil.example"}) == 403
        assert _post(srv.url + "hri", {"id": "q1", "answer": "maybe"}, {"Origin": srv.url.rstrip("/")}) == 400
        assert answers == []
        assert _post(srv.url + "hri", {"id": "q1", "answer": "refuse"}, {"Origin": srv.url.rstrip("/")}) == 200
        assert answers == [("q1", "refuse")]
    finally:
        srv.close()


def test_an_answer_must_come_from_the_page_itself():
    """Red-team E4, E5: an Origin of another scheme (`https://127.0.0.1:PORT`, `evil://localhost:PORT`) or none
    at all, and a text/plain or form body, were taken; a text/plain POST confirmed a person's request."""
    answers: list = []
    srv = ViewServer(0, allow_hri=True, answer=lambda *a: answers.append(a)).start()
    try:
        page = srv.url.rstrip("/")
        body = {"id": "q1", "answer": "confirm"}
        for origin in (f"https://127.0.0.1:{srv.port}", f"evil://localhost:{srv.port}", f"localhost:{srv.port}",
                       f"{page}.evil.example"):
            assert _post(srv.url + "hri", body, {"Origin": origin}) == 403, origin
        assert _post(srv.url + "hri", body) == 403  # no Origin: not the page's fetch
        for content in ("text/plain", "application/x-www-form-urlencoded"):
            assert _post(srv.url + "hri", body, {"Origin": page, "Content-Type": content}) == 403, content
        assert answers == []
        for origin in (page, f"http://localhost:{srv.port}"):
            assert _post(srv.url + "hri", body, {"Origin": origin,
                                                 "Content-Type": "application/json; charset=utf-8"}) == 200
        assert answers == [("q1", "confirm")] * 2
    finally:
        srv.close()


def test_a_page_that_stops_reading_is_dropped_and_its_backlog_freed(server, monkeypatch):
    """Red-team E11: a stalled page's queue held every event published after it stopped (the view went from
    109 to 894 MB with three stalled pages)."""
    monkeypatch.setattr(web_server, "HISTORY_BYTES", 1 << 20)
    monkeypatch.setattr(web_server, "PAGE_BACKLOG_BYTES", 1 << 20)
    stalled, reading = server._subscribe(), server._subscribe()
    event = {"v": 1, "kind": "hri.request", "id": "q", "prompt": "x" * 100_000, "deadline": None}
    for _ in range(30):  # 3 MB
        server.publish("hri.request", event)
        while reading.pending:
            reading.get(timeout=1.0)
    assert stalled not in server._clients and reading in server._clients
    assert stalled.pending == 0 and stalled.get(timeout=1.0) is None  # its stream ends
    assert len(server._history) <= 11  # the history keeps its own bound


def test_event_stream_replays_history_to_a_late_page(server):
    tree, _ = gated_tree()
    tracker = StatusTracker("job", lambda payload: server.publish("status", payload))
    tracker.start(tree)
    tree.tick()
    tracker.tick(tree, 1, 0.02)
    with urllib.request.urlopen(server.url + "events", timeout=5) as stream:
        events = []
        while len(events) < 3:
            kind = stream.readline().decode().strip()
            data = stream.readline().decode().strip()
            stream.readline()
            events.append((kind.removeprefix("event: "), json.loads(data.removeprefix("data: "))))
    assert events[0] == ("hello", {"allow_hri": False, "mode": "live"})
    assert [kind for kind, _ in events[1:]] == ["status", "status"]
    assert events[2][1]["status"] == ["RUNNING", "RUNNING", "INVALID"]


@pytest.mark.slow
@needs_chromium
def test_read_only_page_shows_human_requests_without_answer_buttons(server):
    server.publish("hri.request", messages.hri_request("q2", "Cap the glass?"))
    with Page(server.url) as page:
        page.wait_for("document.querySelector('#requests li[data-id=\"q2\"]') !== null")
        assert "Cap the glass?" in page.evaluate("document.getElementById('requests').textContent")
        assert page.evaluate("document.querySelectorAll('#requests button').length") == 0
