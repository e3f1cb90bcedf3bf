"""Record INSERT demonstrations on the teaching page (`bt-runtime teach`, drivers/teach) the way a person
at the page would give them: in headless Chromium, with mouse drags and key presses only (the page driver
tests/teach/page_driver.py sends real DevTools input events, aimed with the page's own projection).

    PYTHONPATH=. python data/demos/insert/record_on_page.py --out data/demos/insert --count 8

For each demonstration: New scene (the insertion cell, scene_insert.xml, laid out by the next seed); not
recorded, the peg is taken as a person takes it there (drag over it, turn the fingers to its faces,
lower, close, lift) and carried over the table to a start off the hole; then the take: Start, turn the
peg square to the hole, drag it over the hole, lower it key by key into the hole, open, lift, Stop, and
Keep when the peg is down in the hole (else Discard, and the next scene). The server runs in this
process, so that the takes can be judged on the simulated cell (`SimCell.insertion`), and so that the
objects are aimed at where the cell has them: a person aims by eye at the same picture.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tests" / "teach"))
from page_driver import TeachPage  # noqa: E402

from drivers.teach.server import TeachServer  # noqa: E402
from drivers.teach.session import STEP_M, TURN_DEG, SimTeach  # noqa: E402

SCENE = "scene_insert"
HEAD = 0.07              # m: the middle of the peg's head over its base (the glossary's grasp height)
START_OFF = (0.06, 0.08)  # m: where the take starts, off the hole (the scripted teacher's INSERT_FROM)
CARRY_STEPS = 16         # height keys up from the grasp to the start, and down from there into the hole
DEPTH = 0.025            # m: a take is kept when the peg's bottom went this far into the hole


def settled_gripper(page: TeachPage, timeout: float = 5.0) -> None:
    """Wait until the fingers stop moving (closed on the peg, or open)."""
    end, last = time.monotonic() + timeout, None
    while time.monotonic() < end:
        opening = page.state()["tcp"]["gripper"]
        if last is not None and abs(opening - last) < 2:
            return
        last = opening
        time.sleep(0.3)
    raise RuntimeError("the fingers never settled")


def turn_to(page: TeachPage, yaw_deg: float, symmetry: float = 90.0) -> None:
    """Turn the fingers (5 degree key presses) to the yaw of `symmetry`'s repeats nearest `yaw_deg`."""
    now = page.state()["target"]["yaw_deg"]
    wanted = yaw_deg + symmetry * np.round((now - yaw_deg) / symmetry)
    steps = int(round((wanted - now) / TURN_DEG))
    if steps:
        page.press("q" if steps > 0 else "e", abs(steps))
        page.wait_settled()


def lower(page: TeachPage, steps: int) -> None:
    page.press("s" if steps > 0 else "w", abs(steps))
    page.wait_settled()


def demonstrate(page: TeachPage, session: SimTeach) -> tuple[bool, str]:
    """One take on the scene shown; (kept, what happened)."""
    with session.lock:
        peg, peg_q = session.cell.object_pose("peg")
        hole = session.cell.data.site("hole").xpos.copy()
        block_yaw = np.degrees(Rotation.from_matrix(session.cell.data.site("hole").xmat.reshape(3, 3)).as_euler("xyz")[2])
    # the peg, not recorded: over it, the fingers across its head's faces, down to the head, close, lift
    page.drag_to(peg[0], peg[1])
    turn_to(page, np.degrees(Rotation.from_quat(peg_q).as_euler("xyz")[2]))
    lower(page, int(round((page.state()["target"]["position"][2] - peg[2] - HEAD) / STEP_M)))
    page.press("c")
    settled_gripper(page)
    lower(page, -CARRY_STEPS)
    if page.state()["held"] != "peg":
        return False, "the peg was not taken"
    page.drag_to(hole[0] + START_OFF[0], hole[1] + START_OFF[1])
    # the take: square to the hole, over it, down into it, open, up
    page.click_button("start")
    time.sleep(0.5)
    turn_to(page, block_yaw)
    page.drag_to(hole[0], hole[1])
    lower(page, CARRY_STEPS)
    page.press("o")
    settled_gripper(page)
    lower(page, -9)
    page.click_button("stop")
    with session.lock:
        depth, off, tilt = session.cell.insertion("peg", "hole_block")
    what = f"the peg {1000 * depth:.1f} mm in, {1000 * off:.1f} mm off the hole's axis, tilted {tilt:.1f} deg"
    if depth < DEPTH or page.state()["held"] is not None:
        page.click_button("discard")
        return False, what
    page.click_button("keep")
    return True, what


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="folder for the kept takes (insert_taught_NNN.csv)")
    parser.add_argument("--count", type=int, default=8, help="takes to keep")
    parser.add_argument("--seed", type=int, default=100, help="the scene before the first (New scene: the next)")
    parser.add_argument("--rate", type=float, default=100.0, help="demonstration rate, 50 or 100 Hz")
    args = parser.parse_args()
    session = SimTeach("insert", args.out, args.rate, seed=args.seed, scene=SCENE)
    server = TeachServer(session, 0)
    kept, tried = 0, 0
    try:
        session.run()
        server.start()
        with TeachPage(server.url) as page:
            while kept < args.count and tried < 3 * args.count:
                seed = page.click_button("scene")["seed"]
                tried += 1
                ok, what = demonstrate(page, session)
                kept += ok
                print(f"seed {seed}: {'kept' if ok else 'discarded'}: {what}", flush=True)
    finally:
        server.close()
        session.close()
    print(f"{kept} takes kept in {args.out} of {tried} tried")
    return 0 if kept == args.count else 1


if __name__ == "__main__":
    sys.exit(main())
