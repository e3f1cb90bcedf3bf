"""Headless Chromium driven over the DevTools protocol on a pipe (no extra packages): open a page, evaluate
JavaScript in it while it runs."""

from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _high(fd: int) -> int:
    new = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return new


class Page:
    """One Chromium showing `url`; `evaluate(js)` returns the expression's value."""

    def __init__(self, url: str, timeout: float = 20.0, size: tuple[int, int] = (1280, 900)):
        self.timeout = timeout
        self._profile = tempfile.TemporaryDirectory(ignore_cleanup_errors=True)
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()
        # above fd 9, so that bash's `3<&N 4>&M` cannot overwrite one with the other
        to_chrome_r, from_chrome_w = (_high(fd) for fd in (to_chrome_r, from_chrome_w))
        # the DevTools pipe is fds 3 (commands in) and 4 (replies out) of the browser
        cmd = " ".join([CHROMIUM, *FLAGS, f"--window-size={size[0]},{size[1]}", f"--user-data-dir={self._profile.name}", "--remote-debugging-pipe",
                        f"'{url}'", f"3<&{to_chrome_r}", f"4>&{from_chrome_w}"])
        self.proc = subprocess.Popen(["bash", "-c", "exec " + cmd], pass_fds=(to_chrome_r, from_chrome_w),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buffer = b""
        self._ids = 0
        target = self._wait_for_page(url)
        self.session = self._call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.wait_for("document.readyState === 'complete' && location.href.startsWith('http')")

    def _wait_for_page(self, url: str) -> str:
        end = time.monotonic() + self.timeout
        while time.monotonic() < end:
            for info in self._call("Target.getTargets")["targetInfos"]:
                if info["type"] == "page" and info["url"].startswith(url):
                    return info["targetId"]
            time.sleep(0.1)
        raise AssertionError(f"chromium did not open {url}")

    def _call(self, method: str, session: str | None = None, **params) -> dict:
        self._ids += 1
        msg = {"id": self._ids, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._to_chrome, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                chunk = os.read(self._from_chrome, 1 << 16)
                if not chunk:
                    raise AssertionError("chromium closed the DevTools pipe")
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._ids:
                if "error" in reply:
                    raise AssertionError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression: str):
        result = self._call("Runtime.evaluate", self.session, expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise AssertionError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def call(self, method: str, **params) -> dict:
        """A DevTools command to the page (`Page.captureScreenshot`, `Performance.getMetrics`, ...)."""
        return self._call(method, self.session, **params)

    def screenshot(self) -> bytes:
        """The page as it is drawn now, as PNG bytes."""
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def wait_for(self, expression: str, timeout: float | None = None):
        """Poll until `expression` is truthy; its value."""
        end = time.monotonic() + (timeout or self.timeout)
        while time.monotonic() < end:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.05)
        raise AssertionError(f"page never satisfied: {expression}")

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()
        os.close(self._to_chrome)
        os.close(self._from_chrome)
        self._profile.cleanup()

    def __enter__(self) -> Page:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
