"""The web view draws the tree: laid out as boxes, the running node kept in view in a 200-node tree,
handled failures muted and real ones red, folding, a node's ports on click (headless Chromium, checked
on screenshots)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from bus_chromium import CHROMIUM, Page
from bus_trees import wide_tree
from PIL import Image

from bt_runtime import load_tree
from bt_runtime.observe.status import StatusTracker
from bt_runtime.web import ViewServer

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package: chromium)")

RUNNING_RGB = (0xD4, 0x9A, 0x00)
FAILURE_RGB = (0xE0, 0x31, 0x31)
BOX = "document.querySelector('#boxes .node[data-path$=\"{}\"]')"


def rect(page: Page, js: str) -> dict:
    return page.evaluate(f"(() => {{ const r = ({js}).getBoundingClientRect();"
                         " return {x: r.x, y: r.y, w: r.width, h: r.height}; })()")


def pixels(page: Page, box: dict) -> np.ndarray:
    """The screenshot's pixels (RGB) inside `box` (CSS pixels; the page is drawn at scale 1)."""
    image = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)
    x, y = int(box["x"]), int(box["y"])
    return image[y:y + int(box["h"]), x:x + int(box["w"])]


def share_of(colour: tuple, region: np.ndarray, tolerance: int = 30) -> float:
    return float((np.abs(region - np.array(colour)).max(axis=2) <= tolerance).mean())


def inside(inner: dict, outer: dict) -> bool:
    return (inner["x"] >= outer["x"] and inner["y"] >= outer["y"] and inner["x"] + inner["w"] <= outer["x"] + outer["w"]
            and inner["y"] + inner["h"] <= outer["y"] + outer["h"])


@pytest.fixture
def serve(tmp_path):
    servers = []

    def start(tree):
        server = ViewServer(0).start()
        servers.append(server)
        tracker = StatusTracker(tree.root.name, lambda payload: server.publish("status", payload))
        tracker.start(tree)
        tree.tick()
        tracker.tick(tree, 1, 0.02)
        return server

    yield start
    for server in servers:
        server.close()


@pytest.mark.slow
def test_running_node_of_a_200_node_tree_is_drawn_inside_the_viewport_and_handled_failures_are_not_red(
        serve, tmp_path):
    tree = wide_tree(tmp_path, groups=20, leaves=6)
    assert sum(1 for _ in tree.root.iterate()) == 201
    server = serve(tree)
    with Page(server.url) as page:
        running = BOX.format("/hold on")
        page.wait_for(f"{running} && {running}.dataset.status === 'RUNNING' && {running}.style.display === ''")
        viewport = {"x": 0, "y": 0, "w": page.evaluate("innerWidth"), "h": page.evaluate("innerHeight")}
        # the finished groups are folded, the active path is not; the tree is wider than the view
        assert page.evaluate(f"{BOX.format('/group 0')}.dataset.folded") == "true"
        assert page.evaluate(f"{BOX.format('/group 19')}.dataset.folded") == "false"
        assert page.evaluate("document.getElementById('boxes').offsetWidth") > viewport["w"]
        for expand in (False, True):  # folded, then every node drawn (201 boxes, about 9000 px wide)
            if expand:
                page.evaluate("document.getElementById('expand-all').click()")
                page.wait_for(f"{BOX.format('/group 0/try 0')}?.style.display === ''")
                assert page.evaluate("[...document.querySelectorAll('#boxes .node')]"
                                     ".filter(b => b.style.display === '').length") == 201
            page.wait_for(f"(() => {{ const r = {running}.getBoundingClientRect(),"
                          " g = document.getElementById('graph').getBoundingClientRect();"
                          " return r.left >= g.left && r.right <= g.right && r.top >= g.top"
                          " && r.bottom <= g.bottom; })()")
            box = rect(page, running)
            assert inside(box, viewport) and inside(box, rect(page, "document.getElementById('graph')"))
            assert share_of(RUNNING_RGB, pixels(page, box)) > 0.05  # the amber border is drawn there
        # the Fallback's failed first try is routing, drawn muted: in view next to the running node, no red
        handled = BOX.format("/group 19/try 19")
        assert page.evaluate(f"{handled}.dataset.status + ' ' + {handled}.dataset.muted") == "FAILURE true"
        region = pixels(page, rect(page, handled))
        assert region.size and share_of(FAILURE_RGB, region) == 0.0


@pytest.mark.slow
def test_a_failure_nobody_handled_is_red_and_a_click_shows_the_nodes_ports(serve, tmp_path):
    path = tmp_path / "fails.yaml"
    path.write_text("version: 1\nname: fails\nblackboard: {hold: 0.5}\nroot:\n  Sequence:\n    name: job\n"
                    "    children:\n      - Failure\n      - Wait: {name: pause, seconds: '{hold}'}\n")
    tree = load_tree(path)
    server = serve(tree)
    with Page(server.url) as page:
        failed = BOX.format("/Failure")
        page.wait_for(f"{failed}?.dataset.status === 'FAILURE'")
        assert page.evaluate(f"{failed}.dataset.muted") == "false"
        assert share_of(FAILURE_RGB, pixels(page, rect(page, failed))) > 0.05
        page.evaluate(f"{BOX.format('/pause')}.click()")
        page.wait_for("document.querySelector('#details .ports tr[data-key=\"/hold\"]') !== null")
        row = page.evaluate("document.querySelector('#details .ports tr[data-key=\"/hold\"]').textContent")
        assert row == "secondsreads/hold0.5"
        assert "seconds" in page.evaluate("document.querySelector('#details .params').textContent")
        assert page.evaluate("document.querySelector('#blackboard tr[data-key=\"/hold\"]').className") == "port"


@pytest.mark.slow
def test_folding_by_hand_overrides_the_automatic_fold(serve, tmp_path):
    server = serve(wide_tree(tmp_path, groups=3, leaves=2))
    with Page(server.url) as page:
        group = BOX.format("/group 0")
        page.wait_for(f"{group} && {group}.dataset.folded === 'true'")
        assert page.evaluate(f"{group}.querySelector('.fold').textContent") == "▸ 5 · ✔3 ✘2"
        page.evaluate(f"{group}.querySelector('.fold').click()")
        page.wait_for(f"{BOX.format('/group 0/do 0')}?.style.display === ''")
        page.evaluate(f"{BOX.format('/group 2')}.querySelector('.fold').click()")  # fold the running path
        page.wait_for(f"{BOX.format('/group 2/do 2')}?.style.display === 'none'")
        assert "at job/group 2" in page.evaluate("document.getElementById('summary').textContent")
