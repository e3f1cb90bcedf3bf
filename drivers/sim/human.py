"""The simulated person of the human-helper tasks: does what an HRI request's `action` asks, then confirms.

It watches the HRI channel every simulation step; a request it has not seen gets a reaction time (`delay`
plus a seeded uniform jitter, in simulation seconds); when that has passed it performs the action on the
SimCell and confirms. Actions (`ACTIONS`):

- `uncap:<container>`, `cap:<container>`: the cap or lid off or on (`SimCell.remove_cap`, `put_cap`), on the
  table or, held by the gripper, within the person's reach of the handover pose (`cell.HANDOVER_REACH`);
- `take:<object>`: takes it out of the gripper at the handover pose and keeps it (`SimCell.take`);
- `put_away:<container>`: takes it out of the gripper at the handover pose, caps it and stands it in the
  person's corner of the table.

A request without an action is a plain question, confirmed. Anything else is refused with the reason.
With `refusal` > 0 the person also refuses that fraction of requests (seeded), as a busy person would.
Mode "refuse" refuses everything, for tests of that path. Mode "misplace" does what is asked to a held
object (`uncap`, `cap`), then, instead of leaving it in the gripper, takes it and stands it in their
corner, and confirms: the handover ends somewhere the tree did not expect.
"""

from __future__ import annotations

import math
import random
from typing import Any

from bt_runtime.core.backend import service_provider, settings
from bt_runtime.hri.channel import HriChannel, Request, parse_action
from bt_runtime.util.errors import UserError

from ..backend import HUMAN_OPTIONS
from .cell import CAPS, HANDOVER_REACH, SimCell

ACTIONS = ("uncap", "cap", "take", "put_away")
MODES = ("act", "refuse", "misplace")


class SimHuman:
    """Answers `channel`'s requests on `cell`, stepped by the clock it was attached to."""

    def __init__(self, cell: SimCell, channel: HriChannel, delay: float = 2.0, jitter: float = 0.5,
                 seed: int | None = None, mode: str = "act", refusal: float = 0.0):
        if mode not in MODES:
            raise ValueError(f"simulated person mode must be one of {', '.join(MODES)}, got {mode!r}")
        if delay < 0 or jitter < 0:
            raise ValueError(f"simulated person delay and jitter must be >= 0, got {delay}, {jitter}")
        if not 0 <= refusal <= 1:
            raise ValueError(f"simulated person refusal must be a fraction from 0 to 1, got {refusal}")
        self.cell, self.channel, self.mode = cell, channel, mode
        self.delay, self.jitter, self.refusal = delay, jitter, refusal
        self._rng = random.Random(seed)
        self._due: dict[str, float] = {}  # request id -> when the person answers it
        self.done: list[tuple[str, str]] = []  # (request id, action) performed, for tests and evaluation

    def step(self, _dt: float) -> None:
        now = self.channel.clock.now()
        pending = self.channel.pending()
        # a reaction time is drawn once per request, when it is first seen, so that the draws (and a
        # seed's outcome) do not depend on how many steps a request stays pending
        self._due = {r.id: self._due[r.id] if r.id in self._due else now + self._reaction() for r in pending}
        for req in pending:
            if now >= self._due[req.id]:
                self._answer(req)

    def _reaction(self) -> float:
        return max(0.0, self.delay + self._rng.uniform(-self.jitter, self.jitter))

    def _answer(self, req: Request) -> None:
        if self.mode == "refuse":
            self.channel.answer(req.id, "refuse", "the simulated person was told to refuse", by="simulated person")
            return
        if self.refusal and self._rng.random() < self.refusal:
            self.channel.answer(req.id, "refuse", "the simulated person is busy (random refusal)",
                                by="simulated person")
            return
        problem = self._perform(req) if req.action else None
        if problem:
            self.channel.answer(req.id, "refuse", problem, by="simulated person")
        else:
            self.channel.answer(req.id, "confirm", f"did {req.action}" if req.action else "", by="simulated person")

    def _perform(self, req: Request) -> str | None:
        """Do the request's action on the cell; None when done, else why not."""
        verb, target = parse_action(req.action)
        if verb not in ACTIONS:
            return f"the simulated person does not know how to '{verb}' (known: {', '.join(ACTIONS)})"
        if verb != "take" and target not in CAPS:
            return f"'{target}' has no cap or lid (containers: {', '.join(CAPS)})"
        try:
            if verb in ("take", "put_away"):
                self.cell.take(target, reach=HANDOVER_REACH)
            elif self.cell.held() == target and self.cell.handover_distance(target) > HANDOVER_REACH:
                raise ValueError(f"{target} is held {self.cell.handover_distance(target):.2f} m from the "
                                 f"handover pose (the person reaches {HANDOVER_REACH:.2f} m)")
        except (ValueError, KeyError) as exc:
            return f"cannot {verb} {target}: {exc}"
        if self.mode == "misplace" and verb in ("uncap", "cap") and self.cell.held() == target:
            self.cell.take(target, reach=HANDOVER_REACH)   # stood in their corner, not given back
        if verb == "uncap":
            self.cell.remove_cap(target)
        elif verb == "cap" or (verb == "put_away" and not self.cell.is_capped(target)):
            self.cell.put_cap(target)
        self.done.append((req.id, req.action))
        return None


@service_provider(requires=("sim", "hri", "randomization"))
def provide(backend: Any, options: dict[str, Any]) -> None:
    """Service provider (entry point `sim_human` of `bt_runtime.services`, after `hri`): with a simulated
    cell and an HRI channel, attaches the simulated person the options ask for (see `attach`)."""
    if "sim" in backend.services and "hri" in backend.services:
        attach(backend.services["sim"], backend.services["hri"], backend.clock, settings(options),
               backend.services.get("randomization"))


def attach(cell: SimCell, channel: HriChannel, clock: Any, options: dict[str, Any],
           scenario=None) -> SimHuman | None:
    """The simulated person the backend options ask for (`human`: "sim" by default, "refuse", "silent" for
    nobody, "misplace": the object worked on is not given back; `human_delay`, `human_jitter`, `seed`), stepped
    by `clock`; None when silent. A randomised
    cell (`scenario`, a drivers.sim.randomize.Draw) sets the reaction time the options leave out and the
    refusals."""
    human = options.get("human") or "sim"
    if human not in HUMAN_OPTIONS:
        raise UserError(f"option human must be one of {', '.join(HUMAN_OPTIONS)}, got {human!r}")
    if human == "silent":
        return None
    try:
        level = scenario.level if scenario is not None else None
        person = SimHuman(cell, channel, delay=_number(options, "human_delay", level.human_delay_s if level else 2.0),
                          jitter=_number(options, "human_jitter", level.human_jitter_s if level else 0.5),
                          seed=options.get("seed"), mode={"refuse": "refuse", "misplace": "misplace"}.get(human, "act"),
                          refusal=level.refusal_pct / 100 if level else 0.0)
    except ValueError as exc:
        raise UserError(f"simulated person: {exc}") from None
    clock.add_stepper(person.step)
    return person


def _number(options: dict[str, Any], name: str, default: float) -> float:
    value = options.get(name)
    if value is None:
        return default
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number >= 0):
        raise UserError(f"option {name} must be a number of seconds of at least 0, got {value!r}")
    return number
