"""Drive the teaching page (`bt-runtime teach`, drivers/teach) in headless Chromium as a person would: real
mouse and key events through the DevTools protocol (`Input.dispatchMouseEvent`, `Input.dispatchKeyEvent`),
aimed with the page's own projection of the frame on screen (`teach.project`).

    with teach_server("pick", out_dir) as url, TeachPage(url) as page:
        page.click_button("scene")          # start, stop, discard, keep, scene (New scene)
        page.click_button("start")
        page.drag_to(0.30, -0.15)           # the gripper, in the table plane at its height (m, base frame)
        page.press("s", 10)                 # w s: up, down 1 cm; q e: turn 5 deg; c o: close, open
        page.wait_settled()
        page.click_button("stop"); page.click_button("keep")

`state()` is the server's state (`GET /state`: phase, samples, kept files, tcp, target, objects' poses).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "bus"))
from bus_chromium import CHROMIUM, Page  # noqa: E402

__all__ = ["CHROMIUM", "TeachPage", "corrections_run", "teach_server"]

KEYS = {"w": ("KeyW", 87), "s": ("KeyS", 83), "q": ("KeyQ", 81), "e": ("KeyE", 69), "c": ("KeyC", 67),
        "o": ("KeyO", 79), "PageUp": ("PageUp", 33), "PageDown": ("PageDown", 34),
        "W": ("KeyW", 87), "S": ("KeyS", 83), "Q": ("KeyQ", 81), "E": ("KeyE", 69)}   # with shift: fine steps
SHIFT = 8   # the DevTools protocol's modifier bit


@contextlib.contextmanager
def teach_server(skill: str, out: Path | None, *options: str, env: dict | None = None):
    """`bt-runtime teach SKILL --out OUT --port 0 OPTIONS` (OUT None: no --out) in a process of its own;
    yields the page's URL."""
    where = [] if out is None else ["--out", str(out)]
    with _serving(["teach", skill, *where, "--port", "0", *options], env) as (url, _):
        yield url


@contextlib.contextmanager
def corrections_run(tree: Path, *options: str, env: dict | None = None, robot: tuple[str, ...] = ("sim",)):
    """`bt-runtime run TREE --robot ROBOT --realtime --corrections 0 OPTIONS` in a process of its own (`robot`:
    the backend's name and its options); yields the page's URL and the process (its output read by
    `communicate`)."""
    with _serving(["run", str(tree), "--robot", *robot, "--realtime", "--corrections", "0", *options], env) as served:
        yield served


@contextlib.contextmanager
def _serving(argv: list[str], env: dict | None):
    proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})})
    try:
        lines = []
        while " on http://" not in (line := proc.stdout.readline()):   # the xArm SDK prints its version first
            lines.append(line)
            if not line or len(lines) > 20:
                proc.kill()
                raise AssertionError(f"{argv[0]} did not serve its page: {lines!r} {proc.communicate(timeout=10)[1]}")
        yield line.split(" on ", 1)[1].split(" ", 1)[0], proc
    finally:
        if proc.poll() is None:   # still serving (a test that waited for its end has read its output)
            proc.terminate()
            try:
                proc.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()


class TeachPage:
    """The teaching page in headless Chromium."""

    def __init__(self, url: str, timeout: float = 30.0):
        self.page = Page(url, timeout=timeout, size=(1400, 800))
        self.page.wait_for("teach.camera !== null && teach.state !== null")

    # -- reading ---------------------------------------------------------------------------------------
    def state(self) -> dict:
        """The server's state now (`GET /state`)."""
        reply = self.page.call("Runtime.evaluate", expression="fetch('/state').then(r => r.text())",
                               awaitPromise=True, returnByValue=True)
        return json.loads(reply["result"]["value"])

    def pixel(self, x: float, y: float, z: float) -> tuple[float, float]:
        """Where the point (x, y, z) m is on the screen (CSS pixels), by the camera of the frame shown."""
        at = self.page.evaluate(f"teach.project({x}, {y}, {z})")
        if at is None:
            raise AssertionError(f"({x}, {y}, {z}) is behind the page's camera")
        return at[0], at[1]

    # -- a person's input ------------------------------------------------------------------------------
    def mouse(self, kind: str, x: float, y: float, button: str = "left") -> None:
        """One mouse event: kind mousePressed, mouseMoved or mouseReleased, at (x, y) CSS pixels."""
        pressed = {"left": 1, "right": 2}[button] if kind != "mouseReleased" else 0
        self.page.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button=button, buttons=pressed,
                       clickCount=1 if kind != "mouseMoved" else 0)

    def drag_to(self, x: float, y: float, steps: int = 15, seconds: float = 0.6, settle: bool = True) -> None:
        """Press on the gripper's target, drag to the point (x, y) of the plane at its height, release;
        with `settle`, wait until the arm rests there."""
        z = self.state()["target"]["position"][2]
        start = self.pixel(*self.state()["target"]["position"])
        end = self.pixel(x, y, z)
        self.mouse("mousePressed", *start)
        for f in np.linspace(0, 1, steps + 1)[1:]:
            self.mouse("mouseMoved", start[0] + f * (end[0] - start[0]), start[1] + f * (end[1] - start[1]))
            time.sleep(seconds / steps)
        self.mouse("mouseReleased", *end)
        if settle:
            self.wait_settled()

    def press(self, key: str, times: int = 1, gap: float = 0.05) -> None:
        """Press and release `key` `times` times: w s (up, down 1 cm), q e (turn 5 deg), W S Q E (the same
        with shift: 1 mm, 0.5 deg), c o (close, open), PageUp PageDown (as w s)."""
        code, vk = KEYS[key]
        fields = {"key": key, "code": code, "windowsVirtualKeyCode": vk, "modifiers": SHIFT if key in "WSQE" else 0}
        text = {"text": key} if len(key) == 1 else {}
        for _ in range(times):
            self.page.call("Input.dispatchKeyEvent", type="keyDown", **fields, **text)
            self.page.call("Input.dispatchKeyEvent", type="keyUp", **fields)
            time.sleep(gap)

    def click_button(self, name: str) -> dict:
        """Click the button `name` (start, stop, discard, keep, scene; beside a run takeover, done, giveup) with
        the mouse; the state after it."""
        box = self.page.evaluate(f"(() => {{ const b = document.getElementById({json.dumps(name)}); if (!b) return null;"
                                 " const r = b.getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2,"
                                 " b.disabled]; })()")
        if box is None:
            raise AssertionError(f"no button '{name}' on the page")
        if box[2]:
            raise AssertionError(f"the button '{name}' is disabled (the take is {self.state()['phase']})")
        errors = self.page.evaluate("teach.errors")
        self.mouse("mousePressed", box[0], box[1])
        self.mouse("mouseReleased", box[0], box[1])
        self.page.wait_for("teach.idle()")
        if self.page.evaluate("teach.errors") != errors:
            message = self.page.evaluate("document.getElementById('message').textContent")
            raise AssertionError(f"{name}: {message}")
        return self.state()

    def wait_settled(self, timeout: float = 30.0, tolerance: float = 0.003) -> dict:
        """Wait until the page has sent everything and the arm rests at its target; the state then."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.page.evaluate("teach.idle()"):
                s = self.state()
                gap = np.linalg.norm(np.subtract(s["tcp"]["position"], s["target"]["position"]))
                if not s["moving"] and gap < tolerance:
                    return s
            time.sleep(0.1)
        raise AssertionError(f"the arm did not settle at its target within {timeout} s: {self.state()}")

    def close(self) -> None:
        self.page.close()

    def __enter__(self) -> TeachPage:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
