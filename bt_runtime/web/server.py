"""`bt-runtime view`: the live tree page, served by the standard library on 127.0.0.1.

Routes: `/` the page (index.html, app.js, style.css are package files), `/events` a server-sent-event
stream (every event so far, then live ones: `hello`, `status`, `hri.request`, `hri.response`, `debug`),
only when human requests may be answered (`allow_hri`), `POST /hri` with `{"id": ..., "answer": ...}`,
and only with the debugger's buttons (`bt-runtime debug view`), `POST /debug` with `{"tree": ..., "op": ...,
"node": ...}` (bt_runtime.run.debugger's commands), answered with the debugger's reply.
Requests whose Host is not this server (DNS rebinding) or whose Origin is another site are refused.
Bounds: a request (line, headers, body) must arrive within TIMEOUT s of the connection or of the previous
reply, and each write must end within TIMEOUT s; an answer's body is at most MAX_BODY bytes, declared by
its Content-Length; at most MAX_CONNECTIONS connections at once, more are closed at once.
"""

from __future__ import annotations

import io
import json
import logging
import math
import queue
import re
import socket
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files
from typing import Any

from ..bus import messages
from ..bus.session import BusTimeout
from ..observe.monitor import TreeWatcher
from ..run.debugger import debug_keys
from ..util.errors import UserError
from ..util.logthrottle import ThrottledWarning
from .trust import trusted

log = logging.getLogger("bt_runtime.web")

HISTORY = 20000  # events kept for pages that connect later (and for scrubbing)
HISTORY_BYTES = 256 << 20  # and at most this much of them (a 300-node tree's snapshot is about 60 kB)
PAGE_BACKLOG_BYTES = 64 << 20  # a page that falls this far behind the history is ended
TIMEOUT = 10.0  # s for each request to arrive, and for each write
MAX_BODY = 4096  # bytes of an answer's body
MAX_CONNECTIONS = 64
STATIC = {"/": ("index.html", "text/html"), "/index.html": ("index.html", "text/html"),
          "/app.js": ("app.js", "text/javascript"), "/style.css": ("style.css", "text/css")}


class ViewServer:
    """An HTTP server streaming bus events to pages. `publish(kind, msg)` sends one event to every page;
    `answer(id, answer)` is called for a human answer when `allow_hri`."""

    def __init__(self, port: int = 8080, allow_hri: bool = False,
                 answer: Callable[[str, str], None] | None = None, mode: str = "live",
                 debug: Callable[[dict[str, Any]], dict[str, Any]] | None = None):
        self.allow_hri = allow_hri and answer is not None
        self.answer = answer
        self.debug = debug  # a debugger command (the page's body) -> the debugger's reply
        self._history: deque[str] = deque(maxlen=HISTORY)
        self._history_bytes = 0
        self._clients: set[_Page] = set()
        self._lock = threading.Lock()
        self._hello = _event("hello", {"allow_hri": self.allow_hri, "mode": mode, **({"allow_debug": True} if debug else {})})
        try:
            self.httpd = _Server(("127.0.0.1", port), self._handler_class())
        except OSError as exc:
            raise UserError(f"cannot serve the view on 127.0.0.1:{port}: {exc.strerror or exc}") from None
        self.port = self.httpd.server_address[1]
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def publish(self, kind: str, msg: dict[str, Any] | bytes | str) -> None:
        data = msg.decode() if isinstance(msg, bytes) else msg if isinstance(msg, str) else messages.dumps(msg)
        event = f"event: {kind}\ndata: {data}\n\n"
        with self._lock:
            if len(self._history) == self._history.maxlen:
                self._history_bytes -= len(self._history[0])
            self._history.append(event)
            self._history_bytes += len(event)
            while self._history_bytes > HISTORY_BYTES and len(self._history) > 1:
                self._history_bytes -= len(self._history.popleft())
            for client in list(self._clients):
                if not client.put(event):
                    log.warning("a page stopped reading the view's events (%d MB behind): dropped it",
                                client.pending >> 20)
                    self._clients.discard(client)

    def start(self) -> ViewServer:
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True, name="view-server")
        self._thread.start()
        return self

    def run_until_interrupted(self) -> int:
        """Serve (already started) until Ctrl-C, then close; exit status 0."""
        try:
            threading.Event().wait()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()
        return 0

    def close(self) -> None:
        with self._lock:
            for client in self._clients:
                client.end()
        self.httpd.shutdown()
        self.httpd.server_close()

    def _subscribe(self) -> _Page:
        client = _Page()
        with self._lock:
            for event in (self._hello, *self._history):
                client.put(event)
            self._clients.add(client)
        return client

    def _unsubscribe(self, client: _Page) -> None:
        with self._lock:
            self._clients.discard(client)

    def _handler_class(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"
            timeout = TIMEOUT  # of each write (and of each read, which the request's deadline shortens)

            def setup(self) -> None:
                super().setup()
                self.rfile.close()
                self.deadline = _Deadline(self.connection)
                self.rfile = io.BufferedReader(self.deadline)

            def handle_one_request(self) -> None:
                self.deadline.deadline = time.monotonic() + TIMEOUT
                super().handle_one_request()

            def log_message(self, fmt: str, *args: Any) -> None:
                log.debug("%s " + fmt, self.address_string(), *args)

            def _trusted(self, answer: bool = False) -> bool:
                """Whether `trust.trusted` takes the request (an `answer` as a command); forbidden if not."""
                if not trusted(self.headers, server.port, answer):
                    self._reply(HTTPStatus.FORBIDDEN, b"forbidden\n", "text/plain")
                    return False
                return True

            def _reply(self, status: HTTPStatus, body: bytes, ctype: str) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype + "; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                if self.close_connection:
                    self.send_header("Connection", "close")
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
                if not self._trusted():
                    return
                path = self.path.split("?", 1)[0]
                if path == "/events":
                    self._stream()
                elif path in STATIC:
                    name, ctype = STATIC[path]
                    self._reply(HTTPStatus.OK, files(__package__).joinpath(name).read_bytes(), ctype)
                else:
                    self._reply(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")

            def do_POST(self) -> None:  # noqa: N802
                self.close_connection = True  # what is left of a refused body is never read as a request
                if not self._trusted(answer=True):
                    return
                allowed = {"/hri": server.allow_hri, "/debug": server.debug is not None}
                if not allowed.get(self.path):
                    self._reply(HTTPStatus.FORBIDDEN, b"read-only view (start it with --allow-hri, or as "
                                b"`bt-runtime debug view` for the debugger)\n", "text/plain")
                    return
                lengths = self.headers.get_all("Content-Length") or []
                if len(lengths) != 1 or not re.fullmatch(r"[0-9]{1,9}", lengths[0].strip()):
                    self._reply(HTTPStatus.LENGTH_REQUIRED,
                                f"an answer needs one Content-Length of 0 to {MAX_BODY} bytes\n".encode(), "text/plain")
                    return
                length = int(lengths[0])
                if length > MAX_BODY:
                    self._reply(HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                                f"an answer is at most {MAX_BODY} bytes, not {length}\n".encode(), "text/plain")
                    return
                try:
                    body = json.loads(self.rfile.read(length) or b"null")
                except ValueError as exc:
                    self._reply(HTTPStatus.BAD_REQUEST, f"bad request: {exc}\n".encode(), "text/plain")
                    return
                if self.path == "/debug":
                    self._debug(body)
                    return
                try:
                    reply = messages.hri_response(body["id"], body["answer"])
                except (ValueError, KeyError, TypeError) as exc:
                    self._reply(HTTPStatus.BAD_REQUEST, f"bad answer: {exc}\n".encode(), "text/plain")
                    return
                if server.answer is None:  # refused above (`allowed`)
                    raise RuntimeError("an answer reached a view that takes none")
                try:
                    server.answer(reply["id"], reply["answer"])
                except Exception as exc:  # the bus refused it: the page is told, the view goes on
                    log.warning("could not send the answer to %s: %s", reply["id"], exc)
                    self._reply(HTTPStatus.INTERNAL_SERVER_ERROR, f"answer not sent: {exc}\n".encode(), "text/plain")
                    return
                self._reply(HTTPStatus.OK, b"{}", "application/json")

            def _debug(self, body: Any) -> None:
                if server.debug is None:  # refused in do_POST (`allowed`)
                    raise RuntimeError("a debugger command reached a view without the debugger")
                try:
                    reply = server.debug(body)
                except Exception as exc:  # the bus refused, or no debugger answered: the page is told
                    self._reply(HTTPStatus.BAD_GATEWAY, f"the debugger did not answer: {exc}\n".encode(), "text/plain")
                    return
                status = HTTPStatus.OK if reply.get("ok") else HTTPStatus.CONFLICT
                self._reply(status, messages.dumps(reply).encode(), "application/json")

            def _stream(self) -> None:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", "text/event-stream")
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                client = server._subscribe()
                try:
                    while True:
                        event = client.get(timeout=15.0)
                        if event is None:
                            break
                        self.wfile.write(event.encode())
                        self.wfile.flush()
                except OSError:  # the page went away, or stopped reading for TIMEOUT s
                    pass
                finally:
                    server._unsubscribe(client)
                self.close_connection = True

        return Handler


class _Server(ThreadingHTTPServer):
    """At most MAX_CONNECTIONS connections, one thread each; a client that goes away is no error."""

    request_queue_size = socket.SOMAXCONN  # a burst waits to be accepted (or closed), not for a SYN retry

    def __init__(self, *args: Any):
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        self._refused = ThrottledWarning(log)
        super().__init__(*args)

    def verify_request(self, request: Any, client_address: Any) -> bool:
        if self._slots.acquire(blocking=False):
            return True
        self._refused("full", f"the view already has {MAX_CONNECTIONS} connections: closed a new one")
        return False

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        exc = sys.exc_info()[1]
        if isinstance(exc, OSError):  # it closed early, reset, or timed out
            log.debug("connection from %s ended: %s", client_address, exc)
        else:
            log.error("the view failed to serve %s", client_address, exc_info=True)


class _Deadline(io.RawIOBase):
    """A socket's reads, each allowed only the time left until `deadline` (time.monotonic): a request
    that trickles in a byte at a time still ends there, with TimeoutError."""

    def __init__(self, sock: Any):
        self.sock = sock
        self.deadline = math.inf

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("the request took too long")
        self.sock.settimeout(left)
        try:
            received: int = self.sock.recv_into(buffer)
            return received
        finally:
            self.sock.settimeout(TIMEOUT)


class _Page:
    """The events waiting for one page. A page that stops reading while the history's worth of bytes and
    PAGE_BACKLOG_BYTES more pile up is ended (`put` says False): a stalled page cannot hold memory."""

    def __init__(self) -> None:
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._lock = threading.Lock()
        self.pending = 0  # bytes queued and not yet taken

    def put(self, event: str) -> bool:
        if self.pending > HISTORY_BYTES + PAGE_BACKLOG_BYTES:
            self.end()
            return False
        with self._lock:
            self.pending += len(event)
        self._queue.put(event)
        return True

    def end(self) -> None:
        """What is queued is forgotten and the page's stream ends."""
        with self._queue.mutex, self._lock:
            self._queue.queue.clear()
            self.pending = 0
        self._queue.put(None)

    def get(self, timeout: float) -> str | None:
        """The next event (None: the stream ends), or a keep-alive comment after `timeout` s of none."""
        try:
            event = self._queue.get(timeout=timeout)
        except queue.Empty:
            return ": keep-alive\n\n"
        if event is not None:
            with self._lock:
                self.pending -= len(event)
        return event


def _event(kind: str, msg: dict[str, Any]) -> str:
    return f"event: {kind}\ndata: {messages.dumps(msg)}\n\n"


def run_view(bus: Any, port: int, allow_hri: bool = False, ready: Callable[[str], None] = print,
             debug: bool = False) -> int:
    """Serve the live page for every tree on `bus` until interrupted; with `debug`, with the buttons of the
    trees' debuggers (bt_runtime.run.debugger) and their state."""
    def answer(request_id: str, reply: str) -> None:
        bus.put(bus.keys.hri_response, messages.hri_response(request_id, reply))

    server = ViewServer(port, allow_hri, answer if allow_hri else None, debug=debug_command(bus) if debug else None)
    if debug:
        follow_debuggers(bus, server)
    TreeWatcher(bus, on_change=server.publish)
    server.start()
    ready(f"tree view on {server.url} ({'human requests can be answered' if server.allow_hri else 'read-only'});"
          " Ctrl-C to stop")
    return server.run_until_interrupted()


def debug_command(bus: Any) -> Callable[[dict[str, Any]], dict[str, Any]]:
    """The page's debugger command (`{"tree", "op", "node"}`) sent to that tree's debugger: its reply."""
    def command(body: Any) -> dict[str, Any]:
        if not isinstance(body, dict) or not isinstance(body.get("tree"), str) or not isinstance(body.get("op"), str):
            return messages.message("reply", ok=False, error="a debugger command is {tree, op, node}")
        args = {"node": body["node"]} if isinstance(body.get("node"), str) else {}
        msg = messages.message("command", client="the web view", op=body["op"], args=args)
        reply: dict[str, Any] = bus.query(debug_keys(bus.keys, body["tree"])[0], msg, timeout=5.0, kind="reply")[0]
        return reply
    return command


def follow_debuggers(bus: Any, server: ViewServer) -> None:
    """Every debugger's state, as `debug` events (those running now answer at once)."""
    key = debug_keys(bus.keys, "*")[1]

    def forward(msg: dict[str, Any]) -> None:
        if msg.get("ok") and isinstance(msg.get("result"), dict):
            server.publish("debug", msg["result"])
    bus.subscribe(key, forward, kind="reply")
    try:
        for reply in bus.query(key, timeout=0.5, kind="reply", every=True):
            forward(reply)
    except BusTimeout:
        pass
