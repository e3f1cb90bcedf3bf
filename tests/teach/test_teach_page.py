"""The teaching page (`bt-runtime teach`) driven in headless Chromium with real mouse and key events: a
dragged take is written in the demos' CSV at the asked rate, follows the drag and the keys within the
lowered speed limit (the arm moves, it is never put there); takes are refused out of turn; requests of
another site are refused; the real arm's takes are free-drive ones at the rate (on the emulated xArm);
bad options are refused with one message."""

from __future__ import annotations

import json
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest
from page_driver import CHROMIUM, TeachPage, teach_server
from scipy.spatial.transform import Rotation

from bt_runtime.cli.main import main
from drivers.recorder import HEADER
from skills.demos import read_csv

ROOT = Path(__file__).resolve().parents[2]
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package: chromium)")
SPEED = 0.1   # m/s: --max-tcp-speed of the take


@pytest.mark.slow
@needs_chromium
def test_a_dragged_take_is_a_demo_at_the_rate_moved_within_the_limits(tmp_path):
    out = tmp_path / "demos"
    with teach_server("pick", out, "--rate", "50", "--max-tcp-speed", str(SPEED)) as url, TeachPage(url) as page:
        home = np.array(page.state()["tcp"]["position"])
        goal = home + [0.05, -0.12, 0.0]
        assert page.click_button("start")["phase"] == "recording"
        page.drag_to(goal[0], goal[1])
        page.press("s", 3)
        page.press("S", 4)                       # fine: 4 mm more
        page.press("q", 4)
        page.wait_settled()
        page.press("c")
        time.sleep(1.0)
        page.click_button("stop")
        state = page.click_button("keep")
    assert state["kept"] == [str(out / "pick_taught_000.csv")]
    path = Path(state["kept"][0])
    assert path.read_text().splitlines()[0] == ",".join(HEADER)
    demo = read_csv(path)
    assert np.allclose(np.diff(demo.t), 0.02, atol=1e-6)                   # 50 Hz
    end = demo.y[-1]
    assert np.linalg.norm(end[:3] - (goal - [0, 0, 0.034])) < 0.002         # dragged there, then 34 mm down
    turned = Rotation.from_quat(end[3:7]) * Rotation.from_quat(demo.y[0, 3:7]).inv()
    assert np.degrees(turned.magnitude()) == pytest.approx(20, abs=0.5)      # 4 turns of 5 deg
    assert demo.y[0, 7] > 800 and end[7] < 50                                # open, then closed on nothing
    speed = np.linalg.norm(np.diff(demo.y[:, :3], axis=0), axis=1) / np.diff(demo.t)
    assert SPEED * 0.8 < speed.max() < SPEED * 1.05                          # moved at the lowered limit, not put


@pytest.mark.slow
@needs_chromium
def test_takes_out_of_turn_are_refused_and_a_discarded_one_leaves_no_file(tmp_path):
    out = tmp_path / "demos"
    with teach_server("pick", out) as url, TeachPage(url) as page:
        for op in ("stop", "keep", "discard"):   # nothing recorded yet: the page greys them out
            with pytest.raises(AssertionError, match="disabled"):
                page.click_button(op)
        answer = page.page.call("Runtime.evaluate", awaitPromise=True, returnByValue=True, expression=(
            "fetch('/command', {method: 'POST', headers: {'Content-Type': 'application/json'}, "
            "body: JSON.stringify({op: 'keep'})}).then(async r => [r.status, await r.json()])"))["result"]["value"]
        assert answer == [409, {"error": "keep: stop the take first (the take is idle)"}]
        page.click_button("start")
        with pytest.raises(AssertionError, match="disabled"):
            page.click_button("scene")          # a new cell mid-take would jump the arm
        page.press("w", 2)
        page.wait_settled()
        page.click_button("stop")
        assert page.click_button("discard")["phase"] == "idle"
    assert not list(out.glob("*.csv"))


@pytest.mark.slow
@needs_chromium
def test_the_page_aims_with_the_camera_of_the_picture_it_shows(tmp_path):
    """After the camera is orbited and zoomed with the mouse, the page's projection of the glass's lid (a
    pink disc) falls on pink pixels of the picture on screen: what the drag aims with is what is drawn."""
    with teach_server("pick", tmp_path) as url, TeachPage(url) as page:
        before = page.state()["camera"]
        x, y = page.pixel(*page.state()["target"]["position"])
        page.mouse("mousePressed", x, y, button="right")
        for k in range(1, 11):
            page.mouse("mouseMoved", x + 8 * k, y - 3 * k, button="right")
        page.mouse("mouseReleased", x + 80, y - 30, button="right")
        page.page.call("Input.dispatchMouseEvent", type="mouseWheel", x=x, y=y, deltaX=0, deltaY=-100)
        page.page.wait_for("teach.idle()")
        after = page.state()["camera"]
        assert after["azimuth"] == pytest.approx((before["azimuth"] - 24) % 360)
        assert after["elevation"] == pytest.approx(before["elevation"] + 9)
        assert after["distance"] == pytest.approx(before["distance"] / 1.1)
        frame = page.page.evaluate("teach.frame")
        page.page.wait_for(f"teach.frame > {frame + 2}")   # frames drawn from the new camera
        lid = page.state()["objects"]["glass_lid"]["position"]
        u, v = page.pixel(lid[0], lid[1], lid[2] + 0.004)   # its top face
        shot = cv2.imdecode(np.frombuffer(page.page.screenshot(), np.uint8), cv2.IMREAD_COLOR)
    b, g, r = shot[round(v) - 2:round(v) + 3, round(u) - 2:round(u) + 3].reshape(-1, 3).mean(axis=0)
    assert r > 150 and b > 80 and g < 0.75 * r, (r, g, b)   # the lid's pink (0.9, 0.3, 0.6), lit


def test_another_sites_requests_are_refused(tmp_path):
    with teach_server("pick", tmp_path) as url:
        def post(headers: dict) -> int:
            request = urllib.request.Request(url + "command", data=json.dumps({"op": "start"}).encode(),
                                             headers=headers, method="POST")
            try:
                return urllib.request.urlopen(request, timeout=10).status
            except urllib.error.HTTPError as exc:
                return exc.code
        assert post({"Content-Type": "application/json", "Origin": "http://evil.example"}) == 403
        assert post({"Content-Type": "text/plain", "Origin": url.rstrip("/")}) == 403   # a form's body
        state = json.load(urllib.request.urlopen(url + "state", timeout=10))
        assert state["phase"] == "idle"


def test_kept_takes_go_to_the_skills_demos_folder_by_default(tmp_path):
    """Without --out a kept take is where the skill library reads the skill's demonstrations from."""
    with teach_server("insert", None, env={"BT_RUNTIME_DEMOS": str(tmp_path)}) as url:
        def command(op: str) -> dict:
            request = urllib.request.Request(url + "command", data=json.dumps({"op": op}).encode(), method="POST",
                                             headers={"Content-Type": "application/json", "Origin": url.rstrip("/")})
            return json.load(urllib.request.urlopen(request, timeout=10))
        command("start")
        time.sleep(0.3)
        command("stop")
        kept = command("keep")["kept"]
    assert kept == [str(tmp_path / "insert" / "insert_taught_000.csv")]
    assert len(read_csv(kept[0]).t) >= 5


@pytest.mark.parametrize("argv, message", [
    (["teach", "../pick"], "not a plain name"),
    (["teach", "pick", "--rate", "70"], "rate 70 Hz: in simulation the demonstration rate is 50 or 100 Hz"),
    (["teach", "pick", "--rate", "120"], "50 or 100 Hz"),
    (["teach", "pick", "--robot", "xarm"], "--ip IP is required"),
    (["teach", "pick", "--max-tcp-speed", "0.5"], "can only be lowered"),
    (["teach", "pick", "--scene", "nosuch"], "scene 'nosuch': no file"),
    (["teach", "pick", "--randomize", "5"], "level must be one of 0, 1, 2"),
    (["teach", "pick", "--robot", "xarm", "--ip", "127.0.0.9", "--randomize", "1"], "for the simulated cell"),
])
def test_bad_options_are_refused_with_one_message(argv, message, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def guide_base(emulator, turn: float = 0.3, seconds: float = 1.2) -> None:
    """A person turns the arm's base joint by `turn` rad over `seconds` (the emulator's teaching mode)."""
    start = np.array(emulator.controller.arm.measured()[0], dtype=float)
    for s in np.linspace(0, 1, 60):
        q = start.copy()
        q[0] += turn * s
        emulator.controller.guide(q)
        time.sleep(seconds / 60)


@pytest.mark.slow   # the emulated controller's real-time loop, the page and the server side by side
@needs_chromium
def test_on_the_real_arm_a_take_is_a_free_drive_demo(tmp_path):
    sys.path.insert(0, str(ROOT / "tests" / "drivers"))
    from xarm_emulated import emulator_on, next_host

    host = next_host()
    with emulator_on(host) as emulator:
        with teach_server("pick", tmp_path, "--robot", "xarm", "--ip", host, "--rate", "50") as url, \
                TeachPage(url) as page:
            assert page.state()["robot"] == "xarm"
            with pytest.raises(AssertionError, match="disabled"):
                page.click_button("scene")
            page.click_button("start")
            assert emulator.controller.mode == 2                      # the controller's teaching mode
            guide_base(emulator)
            page.click_button("stop")
            assert emulator.controller.mode == 1                      # back to servo mode
            state = page.click_button("keep")
    demo = read_csv(state["kept"][0])
    # the guided turn is in it (the base joint's 0.3 rad moves the TCP about 0.1 m); its rate, read across
    # processes on a loaded machine, is not checked here but below
    assert np.linalg.norm(demo.y[-1, :3] - demo.y[0, :3]) > 0.05


def test_a_free_drive_take_samples_fresh_at_the_rate(tmp_path):
    """The session's sampler on the emulated xArm in this process: 50 Hz of wall time, each sample a new
    reading while the arm is guided."""
    sys.path.insert(0, str(ROOT / "tests" / "drivers"))
    from xarm_emulated import emulator_on, next_host

    from drivers.teach.session import FreeDriveTeach
    from drivers.xarm.robot import XArmRobot

    host = next_host()
    with emulator_on(host) as emulator:
        session = FreeDriveTeach("pick", tmp_path, lambda: XArmRobot(host), 50.0).run()
        try:
            session.command({"op": "start"})
            guide_base(emulator)
            session.command({"op": "stop"})
            kept = session.command({"op": "keep"})["kept"]
        finally:
            session.close()
            session.robot.close()
    demo = read_csv(kept[0])
    assert np.median(np.diff(demo.t)) == pytest.approx(0.02, abs=0.003)
    moving = demo.y[(demo.t > 0.2) & (demo.t < 1.0), 1]
    assert np.mean(np.abs(np.diff(moving)) > 1e-6) > 0.9                # fresh readings, not a cached report
