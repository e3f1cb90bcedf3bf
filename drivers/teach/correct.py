"""Corrections while a tree runs (`bt-runtime run TREE --robot sim --realtime --corrections`): a person takes
the arm over from a running skill on the teaching page, finishes the skill's job (the simulated arm dragged
on the page; the real one guided by hand in the driver's free drive), and what the arm did is kept as a
demonstration of that skill.

Service "corrections" (`Corrections`, served by `drivers.teach.server.TeachServer`, service
"corrections_page"). Every `Skill` node (a MotionLeaf with a `skill` parameter) calls `update` on each of
its ticks; its learned motion (from its first step that is not the move to the motion's start,
`drivers.motion.TO_START`) is sampled after every tick, at the run's tick rate (`--rate`, 50 to 100 Hz: the
thesis' demonstration rate, Table 4.2), into the demos' CSV. The page's buttons:

- Take over (op `takeover`, while a skill runs): on the next tick the arm stops along the driver's
  jerk-limited stop (`Robot.stop`, as a halted motion stops), and the node stays RUNNING without ever
  resuming its motion. Once the arm rests it is the person's: the simulated arm dragged and jogged as when
  teaching (`drivers.teach.session.Jogged`, the same jerk-limited moves; `SimCorrections`), the real one put
  in free drive and guided by hand (`FreeDriveCorrections`); the fingers by their keys.
- Done (op `done`): once the arm rests (out of free drive), the take (the skill's motion up to the take-over and the person's
  part after it: one demonstration from the motion's start in this cell, with this run's task
  parameters) is written to the skill's demos folder (the "skills" service's, or `--corrections-out
  DIR`/SKILL) as `SKILL_correction_NNN.csv`, and the node ends SUCCESS: what follows it in the tree
  judges the result as it judges the skill's own (IsHolding, ObjectAt). The skill's next model is then
  fitted on demonstrations and corrections alike (the library trains on every CSV of the folder;
  `bt-runtime train SKILL --demos FOLDER` does the same).
- Give up (op `giveup`, while the person has the arm or is offered it): nothing is written, the arm stops,
  the node fails.

A skill whose motion is refused before it moves (the limits, the workspace, a collision the check
foresees: `TrajectoryRefused`) does not fail at once: it is offered to the person (phase offered, the
refusal on the page) for `--corrections-offer` seconds of runner time (default 30), the arm at rest where
the refused motion would have started. Take over then hands it over as above, and the correction is the
person's part alone, from there; Give up, or no take-over in time, fails the node with the refusal.

A node halted meanwhile (a Timeout, Ctrl-C) ends the take-over the same way: the arm stopped (out of free
drive), nothing written. The page draws the simulated cell from a copy of its positions taken after every
tick (the run's thread steps it; the page's renderer never reads it while it does), the real arm's
measured joints on the cell's model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
from py_trees.common import Status

from bt_runtime.core.backend import service_provider, settings
from bt_runtime.core.clock import SteppedClock
from bt_runtime.nodes.base import NodeFailure
from bt_runtime.util.errors import UserError

from ..motion import TO_START, command_gripper, last_gripper_command
from ..recorder import Recording
from ..robot import Motion
from .cli import OFFER_S
from .session import RATE_RANGE, Jogged, Refused, Teach, grip_value, joints_scene

TEACH_OPS = {"start", "stop", "keep", "discard", "scene"}


class Corrections(Teach):
    """The corrections of one run's skills (see the module docstring); a subclass hands the arm over.
    Phases: watching (no skill runs), running (a skill's motion, recorded), offered (a skill's motion
    refused before it moved, waiting for the person), stopping (taken over: the arm braking), correcting
    (the person's), finishing (done: the arm coming to rest)."""

    jog_ops = frozenset({"grip"})   # the ops the person's arm takes (the others' refusal says why)

    def __init__(self, robot, rate: float, out_root: str | Path | None = None, offer_s: float = OFFER_S):
        self.robot = robot
        self.out_root = Path(out_root) if out_root else None
        self.offer_s = offer_s
        self._refused = ("", 0.0)   # an offered skill's refusal, and when (runner time) it was offered
        super().__init__("", Path(), rate)
        self.phase = "watching"
        self.node: Any = None               # the Skill node watched
        self.label: str | None = None       # its current step's
        self._asked: str | None = None      # takeover, done or giveup: asked by the page, done by the tick
        self._grip_asked = False
        self._grip_motion: Motion | None = None

    # -- the page's commands (HTTP threads, under `lock`) ----------------------------------------------
    def command(self, body: Any) -> dict:
        op = body.get("op") if isinstance(body, dict) else None
        if op in TEACH_OPS:
            raise Refused(f"{op}: a run's corrections are taken with Take over and Done")
        if op in self.jog_ops and self.phase != "correcting":
            raise Refused(f"{op}: the arm is the run's (take it over first; the corrections are {self.phase})")
        return super().command(body)

    def op_takeover(self, _body) -> str:
        if self.phase not in ("running", "offered"):
            raise Refused(f"takeover: no skill is running (the corrections are {self.phase})")
        self._asked = "takeover"
        return f"taking {self.skill} over: the arm stops"

    def op_done(self, _body) -> str:
        if self.phase != "correcting":
            raise Refused(f"done: the arm is not yours (the corrections are {self.phase})")
        self._asked = "done"
        return "done: the correction is kept once the arm rests"

    def op_giveup(self, _body) -> str:
        if self.phase not in ("offered", "stopping", "correcting"):
            raise Refused(f"giveup: the arm is not yours (the corrections are {self.phase})")
        self._asked = "giveup"
        return "given up: nothing kept, the skill fails"

    def op_grip(self, body) -> str:
        self.grip, self._grip_asked = grip_value(body), True   # commanded by the tick, as the arm's moves
        return ""

    # -- the run's side (its tick thread) --------------------------------------------------------------
    def update(self, node, label: str | None) -> Status | None:
        """Called by a MotionLeaf's tick (`label`: its current step's): the node's status while the person
        has the arm (RUNNING, then SUCCESS when done; NodeFailure when given up), None otherwise."""
        if "skill" not in node.args.spec.params:
            return None   # only skills are corrected
        with self.lock:
            if node is not self.node:
                self._watch(node)
            self.label = label
            if self.phase == "offered" and self._asked is None:
                why, since = self._refused
                if node.now() - since > self.offer_s:
                    self._forget(f"{self.skill} not taken over within {self.offer_s:g} s")
                    raise NodeFailure(f"{why} (not taken over within {self.offer_s:g} s)")
                return Status.RUNNING
            if self.phase == "running" and self._asked != "takeover":
                return None
            if self.phase in ("running", "offered") and self._asked == "takeover":
                self._asked = None
                if self.recording is None:   # taken over before the learned motion began
                    self.recording = Recording(self.robot)
                self.robot.stop()
                self.phase = "stopping"
                node.feedback_message = "taken over by the person (the page): stopping"
            elif self.phase == "stopping" and not self.robot.state().moving:
                commanded = last_gripper_command(self.robot)
                self.grip = float(self.robot.state().gripper if commanded is None else commanded)
                self.message = self._hand_over()
                self.phase = "correcting"
                node.feedback_message = "taken over by the person (the page)"
            if self._asked == "giveup":
                self._take_back()
                self._forget("given up: nothing kept")
                raise NodeFailure("the person gave up the correction (nothing kept)")
            if self.phase == "correcting":
                if self._grip_asked:
                    self._grip_motion, self._grip_asked = command_gripper(self.robot, self.grip), False
                if self._asked == "done":
                    self.phase, self._asked = "finishing", None
                    self._take_back()
                else:
                    self._person_tick()
            if self.phase == "finishing" and self._at_rest():
                try:
                    kept = self._write(self._take().rows, "correction")
                except Refused as exc:
                    kept = f"the correction is lost: {exc}"
                self._forget(kept)
                node.feedback_message = f"corrected by the person: {kept}"
                return Status.SUCCESS
            return Status.RUNNING

    def after_tick(self) -> None:
        """After every tick of the run: the picture's copy of the cell; a tick's sample of the take; a node
        that ended (or was halted) forgotten, the arm stopped if it was the person's."""
        with self.lock:
            self._picture()
            node = self.node
            if node is None:
                return
            if node.status != Status.RUNNING:
                if self.phase in ("stopping", "correcting"):
                    self._take_back()
                self._forget(f"{node.name} ended ({node.status.name})" + (
                    "" if self.phase == "running" else ": the correction is dropped"))
                return
            if self.phase == "running" and self.recording is None and self.label not in (None, TO_START):
                self.recording = Recording(self.robot)   # the learned motion has begun
            if self.recording is not None:
                self.recording.sample()

    def refused(self, node, why: str) -> bool:
        """Called by a Skill whose step was refused before it moved (`why`): offered to the person (phase
        offered: Take over, or Give up) for up to `offer_s` s of runner time instead of failing; False (the
        node fails) when it is not a skill or no offer is to be made."""
        if "skill" not in node.args.spec.params or self.offer_s <= 0:
            return False
        with self.lock:
            if node is not self.node:
                self._watch(node)
            self.phase, self._refused = "offered", (why, node.now())
            self.message = f"{self.skill}'s motion was refused ({why}): take it over to show it, or give up"
            node.feedback_message = f"refused, offered to the person (the page): {why}"
        return True

    def _watch(self, node) -> None:
        self.node, self.skill, self.phase = node, str(node.p("skill")), "running"
        self.recording, self._asked, self._grip_asked, self._grip_motion = None, None, False, None
        library = node.context.services.get("skills")
        root = self.out_root or getattr(library, "demos_dir", None)
        self.out_dir = Path(root or ".") / self.skill

    def _forget(self, message: str) -> None:
        self.node, self.phase, self.recording, self._asked = None, "watching", None, None
        self.message = message

    def _at_rest(self) -> bool:
        return not self.robot.state().moving and not (self._grip_motion is not None and self._grip_motion.running)

    def state(self) -> dict:
        state = super().state()
        state.update(mode="correct", node=None if self.node is None else self.node.name)
        return state

    def close(self) -> None:
        """The run is over (an interrupt ends it without another tick): a take-over still on ends as a halt
        does, the arm taken back (out of free drive) and nothing kept; then the page's threads."""
        with self.lock:
            if self.phase in ("stopping", "correcting"):
                self._take_back()
                self._forget("the run ended: the correction is dropped")
        super().close()

    # -- what a subclass provides (on the tick thread, under `lock`) -----------------------------------
    def _hand_over(self) -> str:
        """The arm, stopped and at rest, is the person's now; what the page says."""
        raise NotImplementedError

    def _person_tick(self) -> None:
        """A tick while the person has the arm."""

    def _take_back(self) -> None:
        """The person's turn ends (done, given up, the node halted): the arm stopped, back under the run."""
        self.robot.stop()

    def _picture(self) -> None:
        """After every tick: what the page's picture needs of the cell."""


class SimCorrections(Jogged, Corrections):
    """The simulated arm's: dragged and jogged on the page as when teaching."""

    robot_kind = "sim"
    jog_ops = frozenset({"drag", "height", "turn", "grip"})

    def __init__(self, robot, cell, rate: float, out_root: str | Path | None = None, offer_s: float = OFFER_S):
        self.cell = cell
        super().__init__(robot, rate, out_root, offer_s)
        self._copy = (cell.data.qpos.copy(), cell.data.mocap_pos.copy(), cell.data.mocap_quat.copy())
        self._view = mujoco.MjData(cell.model)
        self._aim_here()

    def _hand_over(self) -> str:
        self._aim_here()
        return "the arm is yours: drag it, then Done"

    def _person_tick(self) -> None:
        self._follow()

    def _picture(self) -> None:
        data = self.cell.data
        for mine, now in zip(self._copy, (data.qpos, data.mocap_pos, data.mocap_quat), strict=True):
            mine[:] = now

    def state(self) -> dict:
        state = super().state()
        state.update(self.jog_state())
        return state

    def _scene(self):
        model, view = self.cell.model, self._view
        with self.lock:
            view.qpos[:], view.mocap_pos[:], view.mocap_quat[:] = self._copy
        mujoco.mj_kinematics(model, view)
        return model, view


class FreeDriveCorrections(Corrections):
    """The real arm's: put in the driver's free drive (`free_drive`) and guided by hand; the page draws its
    measured joints on the cell's model `twin` (a SimCell: its objects are the model's, not the real ones).
    `robot` may be None until `attach`: the session is made, its renderer up, before the arm connects."""

    robot_kind = "xarm"
    jog_ops = frozenset({"grip", "drag", "height", "turn"})

    def __init__(self, robot, twin, rate: float, out_root: str | Path | None = None, offer_s: float = OFFER_S):
        self.twin = twin
        super().__init__(robot, rate, out_root, offer_s)

    def attach(self, robot) -> None:
        """The arm, once connected."""
        with self.lock:
            self.robot = robot

    def command(self, body: Any) -> dict:
        op = body.get("op") if isinstance(body, dict) else None
        if op in ("drag", "height", "turn") and self.phase == "correcting":
            raise Refused(f"{op}: the real arm is guided by hand in free drive, not dragged on the page")
        return super().command(body)

    def _hand_over(self) -> str:
        self.robot.free_drive(True)
        return "the arm is yours: guide it by hand (free drive), then Done"

    def _take_back(self) -> None:
        self.robot.free_drive(False)

    def _scene(self):
        return joints_scene(self.twin, self.robot)

    def close(self) -> None:
        super().close()
        self.twin.close()


def _rate(options: dict[str, Any]) -> float:
    """`--rate`, which must be the demonstration rate (a correction is sampled every tick)."""
    rate = float(options.get("rate") or 0)
    if not RATE_RANGE[0] <= rate <= RATE_RANGE[1]:
        raise UserError(f"run --corrections: --rate {rate:g}: a correction is sampled every tick, and the "
                        f"demonstration rate is {RATE_RANGE[0]:g} to {RATE_RANGE[1]:g} Hz (the thesis' Table 4.2)")
    return rate


def _offer(given: dict[str, Any]) -> float:
    """`--corrections-offer`: how long a refused skill waits for the person (s, at least 0)."""
    offer = float(given.get("corrections_offer", OFFER_S))
    if not offer >= 0:
        raise UserError(f"run --corrections-offer {offer:g}: give the seconds a refused skill waits (0 or more)")
    return offer


def prepare(backend: str, options: dict[str, Any]) -> FreeDriveCorrections | None:
    """With `run --corrections` on an arm that is not the simulated cell: the real arm's page session, its
    renderer up, before the arm connects. Making the renderer's GL context holds the interpreter for up to
    0.33 s at a stretch on this machine (0.73 s to the first frame); made after the driver connected, that stall outlasts the xArm driver's link
    watchdog (no report for 0.2 s), which then latches a lost link and refuses the run's first motion."""
    given = settings(options)
    if given.get("corrections") is None or backend == "sim":   # the simulated cell's page is made on its cell
        return None
    from ..sim import SimCell

    session = FreeDriveCorrections(None, SimCell(), _rate(options), given.get("corrections_out"), _offer(given))
    session.run()
    session.frame(0, timeout=60)
    return session


@service_provider(provides=("corrections",), requires=("robot", "sim", "skills"), prepare=prepare)
def provide(backend: Any, options: dict[str, Any]) -> None:
    """With `run --corrections [PORT]`: the service "corrections" and its page on 127.0.0.1:PORT."""
    given = settings(options)
    port = given.get("corrections")
    prepared: FreeDriveCorrections | None = options.get("prepared")
    if prepared is not None:
        backend.services["corrections"] = prepared   # closed with the backend, whatever follows
    if port is None:
        return
    from .server import TeachServer

    robot, cell = backend.services.get("robot"), backend.services.get("sim")
    if isinstance(backend.clock, SteppedClock) and not given.get("realtime"):
        raise UserError("run --corrections: give --realtime too (a person corrects in wall time)")
    rate = _rate(options)
    session: Corrections
    if cell is not None:
        session = SimCorrections(robot, cell, rate, given.get("corrections_out"), _offer(given))
        backend.services["corrections"] = session
        session.run()
        session.frame(0, timeout=60)   # the renderer made (the process busy a while) before the first tick
    elif prepared is not None and callable(getattr(robot, "free_drive", None)):
        session = prepared
        session.attach(robot)
    else:
        has = "this backend has no arm" if robot is None else f"{type(robot).__name__} has no free drive"
        raise UserError(f"run --corrections: {has} to hand the arm over by (--robot sim or xarm)")
    server = TeachServer(session, port)
    backend.services["corrections_page"] = server   # closed first (the last added is)
    backend.tick_hooks.append(session.after_tick)
    server.start()
    print(f"corrections on {server.url} (take a running skill over on the page)", flush=True)
