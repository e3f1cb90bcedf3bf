"""Handovers in MuJoCo: the arm holds an object out at the person's handover pose, the simulated person
works on it or takes it (trees/handover.yaml)."""

from pathlib import Path

import numpy as np
import pytest
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime import Context, Runner
from bt_runtime.core.backend import arrange_cell, make_backend
from bt_runtime.core.clock import SteppedClock
from bt_runtime.hri.channel import CONFIRMED, REFUSED, HriChannel
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree
from drivers.sim import SimCell, SimRobot, human
from drivers.sim.human import SimHuman
from drivers.sim.teacher import Teacher, run_steps

TREES = Path(__file__).parents[2] / "trees"


def _run(options: dict, seed: int = 1):
    """trees/handover.yaml (take the glass, hand it over) on the cell of `seed`: the result, the backend and
    every state a request went through."""
    backend = make_backend("sim", {"seed": seed, "human_delay": 0.5, "human_jitter": 0.1, **options})
    states: list[tuple[str, str]] = []
    backend.services["hri"].add_listener(lambda req: states.append((req.id, req.state)))
    doc = read_tree(TREES / "handover.yaml")
    tree = build_tree(doc, {}, Context(clock=backend.clock, services=backend.services, seed=seed))
    return Runner(tree, rate=50, time_limit=120).run(), backend, states


def _stands(cell, name: str) -> tuple[np.ndarray, float]:
    """Where object `name` is and how far (deg) its axis is from up, from the simulator."""
    position, quat = cell.object_pose(name)
    return position, float(np.degrees(np.arccos(Rotation.from_quat(quat).apply([0.0, 0.0, 1.0])[2])))


def test_the_person_takes_the_glass_at_the_handover_pose():
    result, backend, _ = _run({})
    try:
        cell = backend.services["sim"]
        assert result.status == Status.SUCCESS
        assert cell.with_person("glass") and cell.held() is None and cell.is_capped("glass")
    finally:
        backend.close()


def test_a_person_who_refuses_gets_the_glass_put_back_where_it_stood():
    stood = SimCell(seed=1)
    try:
        before = stood.object_pose("glass")[0]
    finally:
        stood.close()
    result, backend, states = _run({"human": "refuse"})
    try:
        cell = backend.services["sim"]
        assert result.status == Status.FAILURE
        assert len({i for i, state in states if state == REFUSED}) == 3   # asked three times, then put back
        position, tilt = _stands(cell, "glass")
        assert cell.held() is None and not cell.with_person("glass") and cell.is_capped("glass")
        assert tilt < 5 and np.linalg.norm((position - before)[:2]) < 0.02
    finally:
        backend.close()


@pytest.mark.slow
def test_a_bottle_not_taken_back_is_put_back_upright_where_it_stood():
    """Level 1, seed 3028 of prepare_mixture_hrc: the person refused both asks to take back the poured
    bottle; the arm went home holding it tool down, turning the open bottle on its side: 5 drops on the
    table. Now NOT_HANDED_OVER puts it back where it stood, upright, and the tree fails."""
    backend = make_backend("sim", {"seed": 1, "human_delay": 0.5, "human_jitter": 0.1})
    try:
        cell, hri = backend.services["sim"], backend.services["hri"]
        refused: list[str] = []

        def refuse_put_away(req):
            if req.pending and (req.action or "").startswith("put_away"):
                refused.append(req.id)
                hri.answer(req.id, "refuse", "busy", by="test")
        hri.add_listener(refuse_put_away)
        stood = cell.object_pose("bottle_a")[0]
        doc = read_tree(TREES / "pour_drink_hrc.yaml")
        arrange_cell(backend, doc.setup, "pour_drink_hrc.yaml")
        tree = build_tree(doc, {}, Context(clock=backend.clock, services=backend.services, seed=1))
        result = Runner(tree, rate=50, time_limit=240).run()
        assert result.status == Status.FAILURE and len(refused) == 3   # three asks
        position, tilt = _stands(cell, "bottle_a")
        assert cell.poured("bottle_a") > 0 and cell.spilled == 0    # poured, then nothing more left it
        assert cell.held() is None and tilt < 5 and np.linalg.norm((position - stood)[:2]) < 0.02
        assert np.allclose(backend.services["robot"].state().position, [0.369, 0.0, 0.197], atol=0.01)  # home
    finally:
        backend.close()


@pytest.fixture(scope="module")
def held_glass():
    """A cell whose gripper holds the lidded glass where it stood, lifted 12 cm (far from the person)."""
    cell = SimCell()
    robot = SimRobot(cell)
    steps = Teacher(cell, np.random.default_rng(0))._grasp_side(robot, "glass", 0.06, 0.12, turn=np.radians(15))
    run_steps(robot, cell, [(kind, 600 if kind == "grip" else arg) for kind, arg in steps], None, 0.01)
    assert cell.held() == "glass"
    yield cell
    cell.close()


def _ask(cell, action: str) -> tuple[str, str]:
    clock = SteppedClock()
    channel = HriChannel(clock)
    clock.add_stepper(SimHuman(cell, channel, delay=0.0, jitter=0.0).step)
    req = channel.request("please", 5, action=action)
    clock.wait(0.05)
    return channel.get(req.id).state, channel.get(req.id).reason


def test_the_person_reaches_a_held_object_only_at_the_handover_pose(held_glass, monkeypatch):
    far = held_glass.handover_distance("glass")
    assert far > human.HANDOVER_REACH
    for action in ("take:glass", "put_away:glass", "uncap:glass"):
        state, reason = _ask(held_glass, action)
        assert state == REFUSED and f"{far:.2f} m from the handover pose" in reason
    assert held_glass.held() == "glass" and held_glass.is_capped("glass")
    # within reach (the reach stretched to where the glass is): opened, then closed and put away
    monkeypatch.setattr(human, "HANDOVER_REACH", far + 0.01)
    assert _ask(held_glass, "uncap:glass")[0] == CONFIRMED and not held_glass.is_capped("glass")
    assert _ask(held_glass, "put_away:glass")[0] == CONFIRMED
    held_glass.step(1.0)
    assert held_glass.with_person("glass") and held_glass.is_capped("glass") and held_glass.held() is None
