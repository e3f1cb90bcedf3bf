"""Which HTTP requests a loopback page server trusts: the rule the live view and the teaching page share."""

from __future__ import annotations

from email.message import Message


def trusted(headers: Message, port: int, command: bool = False) -> bool:
    """The Host is this server (127.0.0.1 or localhost at `port`) and the Origin, if any, is exactly its page
    (scheme included). A `command` must also come from the page: an Origin and a JSON body, which a form or a
    no-cors request of another site cannot send."""
    hosts = {f"127.0.0.1:{port}", f"localhost:{port}"}
    origin = headers.get("Origin")
    content = headers.get("Content-Type", "").split(";", 1)[0].strip().lower()
    return not (headers.get("Host", "") not in hosts
                or (origin is not None and origin not in {f"http://{h}" for h in hosts})
                or (command and (origin is None or content != "application/json")))
