"""`bt-runtime view`: the live tree page, served by the standard library on 127.0.0.1.

Routes: `/` the page (index.html, app.js, style.css are package files), `/events` a server-sent-event
stream (every event so far, then live ones: `hello`, `status`, `hri.request`, `hri.response`), and, only
when human requests may be answered (`allow_hri`), `POST /hri` with `{"id": ..., "answer": ...}`.
Requests whose Host is not this server (DNS rebinding) or whose Origin is another site are refused.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
from collections import deque
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files
from typing import Any

from .. import messages
from ..errors import UserError
from ..monitor import TreeWatcher

log = logging.getLogger("bt_runtime.web")

HISTORY = 20000  # events kept for pages that connect later (and for scrubbing)
HISTORY_BYTES = 256 << 20  # and at most this much of them (a 300-node tree's snapshot is about 60 kB)
PAGE_BACKLOG_BYTES = 64 << 20  # a page that falls this far behind the history is ended
STATIC = {"/": ("index.html", "text/html"), "/index.html": ("index.html", "text/html"),
          "/app.js": ("app.js", "text/javascript"), "/style.css": ("style.css", "text/css")}


class ViewServer:
    """An HTTP server streaming bus events to pages. `publish(kind, msg)` sends one event to every page;
    `answer(id, answer)` is called for a human answer when `allow_hri`."""

    def __init__(self, port: int = 8080, allow_hri: bool = False,
                 answer: Callable[[str, str], None] | None = None, mode: str = "live"):
        self.allow_hri = allow_hri and answer is not None
        self.answer = answer
        self._history: deque[str] = deque(maxlen=HISTORY)
        self._history_bytes = 0
        self._clients: set[_Page] = set()
        self._lock = threading.Lock()
        self._hello = _event("hello", {"allow_hri": self.allow_hri, "mode": mode})
        try:
            self.httpd = ThreadingHTTPServer(("127.0.0.1", port), self._handler_class())
        except OSError as exc:
            raise UserError(f"cannot serve the view on 127.0.0.1:{port}: {exc.strerror or exc}") from None
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def publish(self, kind: str, msg: dict | bytes | str) -> None:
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

            def log_message(self, fmt: str, *args: Any) -> None:
                log.debug("%s " + fmt, self.address_string(), *args)

            def _trusted(self, answer: bool = False) -> bool:
                """The Host is this server and the Origin, if any, is exactly its page (scheme included).
                An `answer` must also come from the page: an Origin and a JSON body, which a form or a
                no-cors request of another site cannot send."""
                hosts = {f"127.0.0.1:{server.port}", f"localhost:{server.port}"}
                origin = self.headers.get("Origin")
                content = self.headers.get("Content-Type", "").split(";", 1)[0].strip().lower()
                if (self.headers.get("Host", "") not in hosts
                        or (origin is not None and origin not in {f"http://{h}" for h in hosts})
                        or (answer and (origin is None or content != "application/json"))):
                    self._reply(HTTPStatus.FORBIDDEN, b"forbidden\n", "text/plain")
                    return False
                return True

            def _reply(self, status: HTTPStatus, body: bytes, ctype: str) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype + "; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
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
                if not self._trusted(answer=True):
                    return
                if self.path != "/hri" or not server.allow_hri:
                    self._reply(HTTPStatus.FORBIDDEN, b"read-only view (start it with --allow-hri)\n", "text/plain")
                    return
                try:
                    length = int(self.headers.get("Content-Length", "0"))
                    body = json.loads(self.rfile.read(min(length, 4096)) or b"null")
                    reply = messages.hri_response(body["id"], body["answer"])
                except (ValueError, KeyError, TypeError) as exc:
                    self._reply(HTTPStatus.BAD_REQUEST, f"bad answer: {exc}\n".encode(), "text/plain")
                    return
                server.answer(reply["id"], reply["answer"])
                self._reply(HTTPStatus.OK, b"{}", "application/json")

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
                except (BrokenPipeError, ConnectionResetError):
                    pass
                finally:
                    server._unsubscribe(client)
                self.close_connection = True

        return Handler


class _Page:
    """The events waiting for one page. A page that stops reading while the history's worth of bytes and
    PAGE_BACKLOG_BYTES more pile up is ended (`put` says False): a stalled page cannot hold memory."""

    def __init__(self):
        self._queue: queue.Queue = queue.Queue()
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


def _event(kind: str, msg: dict) -> str:
    return f"event: {kind}\ndata: {messages.dumps(msg)}\n\n"


def run_view(bus: Any, port: int, allow_hri: bool = False, ready: Callable[[str], None] = print) -> int:
    """Serve the live page for every tree on `bus` until interrupted."""
    def answer(request_id: str, reply: str) -> None:
        bus.put(bus.keys.hri_response, messages.hri_response(request_id, reply))

    server = ViewServer(port, allow_hri, answer if allow_hri else None)
    TreeWatcher(bus, on_change=server.publish)
    server.start()
    ready(f"tree view on {server.url} ({'human requests can be answered' if server.allow_hri else 'read-only'});"
          " Ctrl-C to stop")
    return server.run_until_interrupted()
