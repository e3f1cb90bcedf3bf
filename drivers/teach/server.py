"""The teaching page's HTTP server (standard library, on 127.0.0.1), one thread per connection.

Routes: `/` the page (`page/index.html`, `teach.js`, `teach.css`, package files), `GET /state` the
session's state as JSON, `GET /frame.jpg?after=N` the newest frame after frame N (waiting up to 2 s for
it; 503 before the first), its number and camera in the headers `X-Frame` and `X-Camera` (JSON), and `POST /command` with a
JSON body `{"op": ...}` (`drivers.teach.session`), answered with the state (409 with `{"error": ...}`
when refused, 400 when malformed). As the live view (`bt_runtime.web.server`) it refuses requests whose
Host is not this server or whose Origin is another site, and a command must come from the page (an
Origin and a JSON body); bodies are at most MAX_BODY bytes. The HTTP threads only read and queue: the
physics and the rendering run in the session's own threads.
"""

from __future__ import annotations

import json
import logging
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files
from urllib.parse import parse_qs, urlsplit

from bt_runtime.util.errors import UserError
from bt_runtime.web.trust import trusted

from ..robot import RobotError
from .session import Refused

log = logging.getLogger("drivers.teach")

MAX_BODY = 4096
TIMEOUT = 10.0
STATIC = {"/": ("index.html", "text/html"), "/index.html": ("index.html", "text/html"),
          "/teach.js": ("teach.js", "text/javascript"), "/teach.css": ("teach.css", "text/css")}


class TeachServer:
    """Serves `session` (a `drivers.teach.session.Teach`) on 127.0.0.1:`port` (0: a free one)."""

    def __init__(self, session, port: int = 8090):
        self.session = session
        try:
            self.httpd = ThreadingHTTPServer(("127.0.0.1", port), self._handler())
        except OSError as exc:
            raise UserError(f"cannot serve the teaching page on 127.0.0.1:{port}: {exc.strerror or exc}") from None
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="teach-http", daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def start(self) -> TeachServer:
        self._thread.start()
        return self

    def close(self) -> None:
        if self._thread.is_alive():   # shutdown() waits for a serve_forever that was never started
            self.httpd.shutdown()
        self.httpd.server_close()

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"
            timeout = TIMEOUT

            def log_message(self, fmt, *args) -> None:
                log.debug("%s " + fmt, self.address_string(), *args)

            def _trusted(self, command: bool = False) -> bool:
                if not trusted(self.headers, server.port, command):   # the live view's rule
                    self._reply(HTTPStatus.FORBIDDEN, b"forbidden\n", "text/plain")
                    return False
                return True

            def _reply(self, status: HTTPStatus, body: bytes, ctype: str, headers: dict | None = None) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype + ("; charset=utf-8" if ctype.startswith("text") or
                                                          ctype.endswith("json") else ""))
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                for name, value in (headers or {}).items():
                    self.send_header(name, value)
                self.end_headers()
                self.wfile.write(body)

            def _json(self, status: HTTPStatus, value) -> None:
                self._reply(status, json.dumps(value).encode(), "application/json")

            def do_GET(self) -> None:  # noqa: N802 (http.server's naming)
                if not self._trusted():
                    return
                url = urlsplit(self.path)
                if url.path == "/state":
                    with server.session.lock:
                        self._json(HTTPStatus.OK, server.session.state())
                elif url.path == "/frame.jpg":
                    try:
                        after = int(parse_qs(url.query).get("after", ["0"])[0])
                    except ValueError:
                        after = 0
                    n, jpeg, camera = server.session.frame(after)
                    if n == 0:
                        self._reply(HTTPStatus.SERVICE_UNAVAILABLE, b"no frame rendered yet\n", "text/plain")
                    else:
                        self._reply(HTTPStatus.OK, jpeg, "image/jpeg", {"X-Frame": str(n), "X-Camera": json.dumps(camera)})
                elif url.path in STATIC:
                    name, ctype = STATIC[url.path]
                    self._reply(HTTPStatus.OK, files(__package__).joinpath("page", name).read_bytes(), ctype)
                else:
                    self._reply(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")

            def do_POST(self) -> None:  # noqa: N802
                self.close_connection = True
                if not self._trusted(command=True):
                    return
                if self.path != "/command":
                    self._reply(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
                    return
                try:
                    length = int(self.headers.get("Content-Length", ""))
                except ValueError:
                    length = -1
                if not 0 <= length <= MAX_BODY:
                    self._reply(HTTPStatus.LENGTH_REQUIRED, f"a command needs a Content-Length of 0 to {MAX_BODY}\n"
                                .encode(), "text/plain")
                    return
                try:
                    state = server.session.command(json.loads(self.rfile.read(length) or b"null"))
                except ValueError as exc:
                    self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
                except (Refused, RobotError) as exc:
                    with server.session.lock:
                        server.session.message = str(exc)
                    self._json(HTTPStatus.CONFLICT, {"error": str(exc)})
                else:
                    self._json(HTTPStatus.OK, state)

        return Handler
