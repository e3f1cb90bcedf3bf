"""Taking a running skill over (drivers.teach.correct) in a MuJoCo run in this process, the page's commands
sent to the service as its HTTP server would: the arm comes to rest along the driver's jerk-limited stop,
its joints never faster than the limit and never jumping; the skill's motion is not resumed; Done keeps the
motion and the person's part as one demonstration and the node ends SUCCESS; Give up keeps nothing."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from bt_runtime.core.backend import make_backend
from bt_runtime.core.context import Context
from bt_runtime.run.runner import Runner
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree
from drivers.teach.correct import SimCorrections
from drivers.teach.session import Refused
from skills.demos import load_demos

RATE = 100.0
TREE = """version: 2
name: one_pick
poses:
  high: {position: [0.35, 0.0, 0.30], rpy_deg: [180, 0, 0]}
root:
  Sequence:
    children:
      - MoveTo: {pose: high}
      - Skill: {skill: pick, goal: {position: [0.40, -0.05, 0.03]}}
"""


class Person:
    """An observer standing for the page: takes the skill over once its motion goes faster than `fast` m/s, then
    (`then`) Done or Give up once the arm has rested `rest` s; records the arm's joints every tick."""

    def __init__(self, session: SimCorrections, cell, fast: float = 0.1, then: str = "done", rest: float = 1.0):
        self.session, self.cell, self.fast, self.then, self.rest = session, cell, fast, then, rest
        self.q: list[np.ndarray] = []
        self.qd: list[np.ndarray] = []
        self.phases: list[str] = []
        self.tcp: list[np.ndarray] = []
        self.ended: Status | None = None
        self._since: float | None = None

    def start(self, tree, context) -> None:
        pass

    def tick(self, tree, ticks, now) -> None:
        s = self.session
        self.q.append(self.cell.data.qpos[:6].copy())
        self.qd.append(self.cell.data.qvel[:6].copy())
        self.tcp.append(self.cell.data.site("tcp").xpos.copy())
        self.phases.append(s.phase)
        speed = np.linalg.norm(self.tcp[-1] - self.tcp[-2]) * RATE if len(self.tcp) > 1 else 0.0
        if s.phase == "running" and s.recording is not None and speed > self.fast:
            s.command({"op": "takeover"})
        elif s.phase == "correcting":
            self._since = now if self._since is None else self._since
            if now - self._since >= self.rest and s._asked is None:
                s.command({"op": self.then})

    def stop(self, tree, status) -> None:
        self.ended = status


def run(tmp_path, then: str):
    backend = make_backend("sim", {"seed": 11})
    session = SimCorrections(backend.services["robot"], backend.services["sim"], RATE, out_root=tmp_path)
    backend.services["corrections"] = session
    backend.tick_hooks.append(session.after_tick)
    person = Person(session, backend.services["sim"], then=then)
    try:
        (tmp_path / "one_pick.yaml").write_text(TREE)
        tree = build_tree(read_tree(tmp_path / "one_pick.yaml"), {}, Context(clock=backend.clock, services=backend.services, seed=11,
                                                         tick_hooks=backend.tick_hooks))
        result = Runner(tree, rate=RATE, time_limit=60, observers=[person]).run()
        limits = backend.services["robot"].limits
    finally:
        backend.close()
    return result, person, limits


def test_a_take_over_stops_the_arm_within_its_limits_and_done_keeps_the_take(tmp_path):
    result, person, limits = run(tmp_path, "done")
    assert result.status == Status.SUCCESS, result
    phases = person.phases
    first = phases.index("stopping")
    handed = phases.index("correcting")
    speed = np.linalg.norm(np.diff(person.tcp, axis=0), axis=1) * RATE
    assert speed[first - 1] > 0.1             # the arm was moving fast when it was taken over
    qd = np.abs(np.array(person.qd))
    assert qd.max() <= limits.max_joint_speed  # through the stop (and the whole run) within the joints' limit
    # no jump: between ticks no joint moves more than the limit allows, nor does its speed change by more
    # than the stop's deceleration allows (here under a tenth of the limit per tick)
    steps = np.abs(np.diff(np.array(person.q), axis=0))
    assert steps.max() <= limits.max_joint_speed / RATE
    assert np.abs(np.diff(qd[first - 1:handed + 1], axis=0)).max() < 0.1 * limits.max_joint_speed
    assert speed[handed - 1] < 0.005          # at rest when handed over ...
    rest = slice(handed, len(speed) - 1)
    assert speed[rest].max() < 0.005          # ... and the skill's motion never resumed (the person did nothing)
    kept = sorted(tmp_path.glob("pick/*.csv"))
    assert [f.name for f in kept] == ["pick_correction_000.csv"]
    demo = load_demos(kept[0])[0]
    assert np.allclose(np.diff(demo.t), 1 / RATE, atol=1e-6)
    # from the learned motion's start (the move to it left out) to the rest after the stop
    assert len(demo.t) >= (handed - first) + 100


def test_given_up_the_node_fails_and_nothing_is_kept(tmp_path):
    result, person, _ = run(tmp_path, "giveup")
    assert result.status == Status.FAILURE
    assert not list(tmp_path.rglob("*.csv"))
    assert person.phases[-1] == "watching"


def test_the_page_cannot_jog_the_arm_the_run_has(tmp_path):
    backend = make_backend("sim", {"seed": 11})
    try:
        session = SimCorrections(backend.services["robot"], backend.services["sim"], RATE, out_root=tmp_path)
        for op in ({"op": "drag", "x": 0.3, "y": 0.0}, {"op": "grip", "open": False}, {"op": "takeover"},
                   {"op": "done"}, {"op": "start"}):
            with pytest.raises(Refused):
                session.command(op)
    finally:
        backend.close()


class GuidingPerson(Person):
    """The person at the real arm: takes the moving skill over, then guides the base joint by hand (the
    emulator's teaching mode) in a thread of its own while the run ticks, then Done."""

    def __init__(self, session, emulator):
        super().__init__(session, None, fast=0.03)
        self.emulator, self.guide, self.modes = emulator, None, []

    def tick(self, tree, ticks, now) -> None:
        import threading

        from test_teach_page import guide_base

        s = self.session
        self.tcp.append(np.asarray(s.robot.state().position))
        self.phases.append(s.phase)
        self.modes.append(self.emulator.controller.mode)
        speed = np.linalg.norm(self.tcp[-1] - self.tcp[-2]) * 50 if len(self.tcp) > 1 else 0.0
        if s.phase == "running" and s.recording is not None and speed > self.fast:
            s.command({"op": "takeover"})
        elif s.phase == "correcting" and self.guide is None:
            self.guide = threading.Thread(target=guide_base, args=(self.emulator,))
            self.guide.start()
        elif s.phase == "correcting" and not self.guide.is_alive() and s._asked is None:
            s.command({"op": "done"})


@pytest.mark.slow   # the emulated controller's real-time loop
def test_on_the_real_arm_a_take_over_is_free_drive_guided_by_hand(tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "drivers"))
    from xarm_emulated import emulator_on, next_host

    from bt_runtime.core.backend import Backend
    from bt_runtime.core.clock import WallClock
    from drivers.sim import SimCell
    from drivers.teach.correct import FreeDriveCorrections
    from drivers.xarm.robot import XArmRobot
    from skills.library import SkillLibrary

    host = next_host()
    with emulator_on(host) as emulator:
        robot = XArmRobot(host)
        session = FreeDriveCorrections(robot, SimCell(), 50.0, out_root=tmp_path)
        backend = Backend(WallClock(), {"robot": robot, "skills": SkillLibrary(models_dir=tmp_path / "models"),
                                        "corrections": session})
        backend.tick_hooks.append(session.after_tick)
        person = GuidingPerson(session, emulator)
        try:
            (tmp_path / "one_pick.yaml").write_text(TREE)
            tree = build_tree(read_tree(tmp_path / "one_pick.yaml"), {},
                              Context(clock=backend.clock, services=backend.services, tick_hooks=backend.tick_hooks))
            result = Runner(tree, rate=50, time_limit=120, observers=[person]).run()
        finally:
            backend.close()
    assert result.status == Status.SUCCESS, result
    handed = person.phases.index("correcting")
    assert person.modes[handed] == 2 and person.modes[-1] == 1   # free drive (teaching mode), then servo again
    kept = sorted(tmp_path.glob("pick/*.csv"))
    assert [f.name for f in kept] == ["pick_correction_000.csv"]
    demo = load_demos(kept[0])[0]
    # the guided turn of the base (0.3 rad: about 0.1 m at the TCP) is in the take, after the skill's motion
    assert np.linalg.norm(demo.y[-1, :3] - person.tcp[handed]) > 0.05


@pytest.mark.parametrize("options, says", [
    ((), "give --realtime too"),
    (("--realtime", "--rate", "200"), "--rate 200: a correction is sampled every tick"),
])
def test_run_corrections_refuses_a_run_no_person_can_correct(tmp_path, capsys, options, says):
    from bt_runtime.cli.main import main

    (tmp_path / "one_pick.yaml").write_text(TREE)
    code = main(["run", str(tmp_path / "one_pick.yaml"), "--robot", "sim", "--corrections", "0", *options])
    assert code != 0
    assert says in capsys.readouterr().err
