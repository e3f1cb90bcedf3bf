"""Teaching in the browser, end to end: PICK demonstrations dragged on the teaching page in headless
Chromium (real mouse and key events), kept as CSV at 100 Hz, trained with `bt-runtime train`, and the
taught model executed by a tree (trees/common.yaml's PICK: locate, learned pick, IsHolding) to SUCCESS in
MuJoCo on a layout none of the demonstrations had."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from page_driver import CHROMIUM, TeachPage, teach_server
from scipy.spatial.transform import Rotation

from skills.demos import load_demos

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package: chromium)")

ROOT = Path(__file__).resolve().parents[2]
DEMO_SEEDS = (1, 2, 3, 4)   # the cell's layouts the demonstrations are taught in (New scene from seed 0)
RUN_SEED = 11               # the layout the tree runs in
GRASP_ABOVE = 0.005         # m: the TCP is lowered to this above the cube's centre
DWELL_S = 1.5               # s at rest over the grasp before the fingers close
TREE = """version: 2
name: taught_pick
include: [{common}]
root:
  Sequence:
    name: taught pick
    children:
      - SubTree: {{ref: PICK, object: red_cube}}
      - SubTree: {{ref: HOME}}
"""


def settled_gripper(page: TeachPage, timeout: float = 5.0) -> float:
    """Wait until the fingers stop moving (closed, or on an object); their opening then."""
    end, last = time.monotonic() + timeout, None
    while time.monotonic() < end:
        opening = page.state()["tcp"]["gripper"]
        if last is not None and abs(opening - last) < 2:
            return opening
        last = opening
        time.sleep(0.3)
    raise AssertionError("the fingers never settled")


def demonstrate_pick(page: TeachPage, cube: str = "red_cube") -> dict:
    """One PICK as a person at the page would teach it: start, `guide_pick`, stop, keep. Returns the state
    after keeping."""
    page.click_button("start")
    guide_pick(page, cube)
    page.click_button("stop")
    return page.click_button("keep")


def guide_pick(page: TeachPage, cube: str = "red_cube") -> None:
    """Drag the gripper over the cube, turn it to the cube's faces, lower it, close the fingers, lift."""
    state = page.state()
    position, orientation = state["objects"][cube]["position"], state["objects"][cube]["orientation"]
    page.drag_to(position[0], position[1])
    yaw = np.degrees(Rotation.from_quat(orientation).as_euler("xyz")[2])
    yaw = (yaw + 45) % 90 - 45                       # the nearest face pair to the fingers
    turn = round((yaw - state["target"]["yaw_deg"]) / 5)
    page.press("q" if turn > 0 else "e", abs(turn))
    page.wait_settled()
    down = round((page.state()["target"]["position"][2] - position[2] - GRASP_ABOVE) / 0.01)
    page.press("s", down)
    page.wait_settled()
    # a careful person rests before closing: the learners take the demos' mean gripper profile against
    # phase, so closing at once on arriving set the mean closing before the slowest demos' arrival, and the
    # learned motion went on down past the grasp into the table's clearance
    time.sleep(DWELL_S)
    page.press("c")
    settled_gripper(page)
    page.press("w", 12)
    page.wait_settled()


@pytest.mark.slow
def test_dragged_pick_demos_train_a_model_a_tree_picks_with(tmp_path):
    demos, models = tmp_path / "demos", tmp_path / "models"
    with teach_server("pick", demos / "pick") as url, TeachPage(url) as page:
        page.click_button("start")   # a take started and thrown away leaves no file
        page.click_button("stop")
        assert page.click_button("discard")["kept"] == []
        for seed in DEMO_SEEDS:
            assert page.click_button("scene")["seed"] == seed
            assert demonstrate_pick(page)["held"] == "red_cube"
    files = sorted((demos / "pick").glob("*.csv"))
    assert [f.name for f in files] == [f"pick_taught_{n:03d}.csv" for n in range(len(DEMO_SEEDS))]
    for demo in load_demos(demos / "pick"):
        assert np.allclose(np.diff(demo.t), 0.01, atol=1e-6)           # 100 Hz, Table 4.2's top rate
        assert demo.y[0, 7] > 800 and demo.y[-1, 7] < 500                # taken open, ends closed on the cube

    model = models / "pick_dmp.npz"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "BT_RUNTIME_DEMOS": str(demos), "BT_RUNTIME_MODELS": str(models)}
    trained = subprocess.run([sys.executable, "-m", "bt_runtime", "train", "pick", "--method", "dmp", "--demos",
                              str(demos / "pick"), "--out", str(model)], env=env, capture_output=True, text=True)
    assert trained.returncode == 0, trained.stderr
    stamp = model.stat().st_mtime_ns

    tree = tmp_path / "taught_pick.yaml"
    tree.write_text(TREE.format(common=ROOT / "trees" / "common.yaml"))
    run = subprocess.run([sys.executable, "-m", "bt_runtime", "run", str(tree), "--robot", "sim", "--seed",
                          str(RUN_SEED), "--include-dir", str(ROOT / "trees")], env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "SUCCESS" in run.stdout + run.stderr
    assert model.stat().st_mtime_ns == stamp   # the tree used the trained model, not one it trained itself
