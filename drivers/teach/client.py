"""The teaching page's HTTP API (drivers/teach/server.py) as a script uses it, as the page's own script does:
`GET /state`, `POST /command`. For scripted takes and corrections (bench/corrections.py, the tests)."""

from __future__ import annotations

import json
import time
import urllib.request
from collections.abc import Callable


class PageClient:
    """The page at `url` (as `teach` or `run --corrections` print it)."""

    def __init__(self, url: str):
        self.url = url.rstrip("/")

    def state(self) -> dict:
        """The session's state (phase, skill, tcp, target, objects, ...)."""
        with urllib.request.urlopen(f"{self.url}/state", timeout=10) as reply:
            return json.loads(reply.read())

    def command(self, op: str, **fields) -> dict:
        """A button or key of the page (`op`: takeover, done, giveup, drag, height, turn, grip, ...)."""
        request = urllib.request.Request(f"{self.url}/command", data=json.dumps({"op": op, **fields}).encode(),
                                         headers={"Content-Type": "application/json", "Origin": self.url})
        with urllib.request.urlopen(request, timeout=10) as reply:
            return json.loads(reply.read())

    def wait(self, test: Callable[[dict], bool], what: str, timeout: float = 120.0) -> dict:
        """The first state that passes `test`, polled every 50 ms; RuntimeError naming `what` after `timeout` s."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            state = self.state()
            if test(state):
                return state
            time.sleep(0.05)
        raise RuntimeError(f"timed out waiting for {what}: {self.state()}")

    def settled(self) -> dict:
        """The state once the person's (simulated) arm rests at the page's target, within 3 mm."""
        def at_target(s):
            gap = sum((a - b) ** 2 for a, b in zip(s["tcp"]["position"], s["target"]["position"], strict=True)) ** 0.5
            return s["phase"] == "correcting" and not s["moving"] and gap < 0.003
        return self.wait(at_target, "the arm at its target")
