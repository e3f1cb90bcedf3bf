"""Judges of a task run from the simulator's ground truth. A judge watches every tick (what the gripper held, whether the glass
was capped while it was being shaken) and rules at the end:

- pick_and_place: pick (the object was held), place (it rests on/in the target, let go);
- collect_objects: pick and place per object (every cube that was on the table must end in the basket);
- pour_drink*: pick (the bottle was held), pour (the glass holds the requested quantity within 15 % and
  nothing was spilled), place (the bottle stands upright on the table, let go);
- pour_drink_hrc, prepare_mixture_hrc (the handovers): as their tasks, with every bottle and the glass
  picked, and place judged where the arm gives things to the person: each bottle with the person, capped
  and standing; the glass with the person;
- prepare_mixture: pour per recipe item (what left that bottle within 15 % of its quantity, none
  spilled), shake (the held glass oscillated, off its moving average, for at least SHAKE_TIME, and was
  capped all the while), place (the glass stands upright on the table, let go);
- any other tree: its root's result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Rotation

from ..sim.cell import CAPS

QUANTITY_TOLERANCE = 0.15
SHAKE_WINDOW = 0.4       # s: the glass's held motion minus its moving average over this is the shaking
SHAKE_AMPLITUDE = 0.002  # m: ... and it is being shaken while that exceeds this
SHAKE_TIME = 0.5         # s of shaking that count as a shake
UPRIGHT = np.radians(10)
# Where an object counts as placed, in the target's frame: (half x, half y, z min, z max), m. In the
# basket, up to 0.14: a cube resting on two others within its walls is in it (its top above the 8 cm rim).
TARGET_BOXES = {"tray": (0.10, 0.075, 0.005, 0.06), "basket": (0.095, 0.07, 0.0, 0.14)}
CUBES = ("red_cube", "green_cube", "blue_cube")


@dataclass
class Verdict:
    subtasks: dict[str, list[bool]]   # subtask -> outcomes (a subtask may occur several times per trial)
    causes: list[str]


class Judge:
    """Watches a run (`tick`) and rules on it (`verdict`); subclasses know one task."""

    def __init__(self, cell, board: dict[str, Any]):
        self.cell, self.board = cell, board
        self.held: set[str] = set()

    def tick(self, now: float) -> None:
        name = self.cell.held()
        if name:
            self.held.add(name)

    def verdict(self, tree_ok: bool) -> Verdict:
        return Verdict({}, [])

    # -- ground-truth checks ----------------------------------------------------------------------------
    def on_target(self, obj: str, target: str) -> tuple[bool, str]:
        p, _ = self.cell.object_pose(obj)
        tp, tq = self.cell.object_pose(target)
        local = Rotation.from_quat(tq).inv().apply(p - tp)
        hx, hy, z0, z1 = TARGET_BOXES[target]
        inside = abs(local[0]) < hx and abs(local[1]) < hy and z0 < local[2] < z1
        free = self.cell.held() != obj
        if inside and free:
            return True, ""
        where = np.round(p, 3).tolist()
        return False, f"{obj} not {'let go' if inside else f'in/on the {target}'} (at {where})"

    def standing(self, obj: str) -> tuple[bool, str]:
        p, q = self.cell.object_pose(obj)
        tilt = float(np.arccos(np.clip(Rotation.from_quat(q).apply([0, 0, 1.0])[2], -1, 1)))
        ok = tilt < UPRIGHT and abs(p[2]) < 0.01 and self.cell.held() != obj
        return ok, "" if ok else f"{obj} not standing on the table, let go (at {np.round(p, 3).tolist()}, " \
                                 f"tilted {np.degrees(tilt):.0f} deg)"


def _quantity_ok(poured: int, wanted: float) -> bool:
    return abs(poured - wanted) <= QUANTITY_TOLERANCE * wanted


class PickAndPlace(Judge):
    def verdict(self, tree_ok):
        obj, target = self.board.get("object", "red_cube"), self.board.get("target", "tray")
        placed, why = self.on_target(obj, target)
        picked = obj in self.held
        return Verdict({"pick": [picked], "place": [placed]},
                       [] if placed else [why if picked else f"{obj} never picked"])


class CollectObjects(Judge):
    def verdict(self, tree_ok):
        target = self.board.get("target", "basket")
        picks, places, causes = [], [], []
        for cube in CUBES:
            placed, why = self.on_target(cube, target)
            picks.append(cube in self.held)
            places.append(placed)
            if not placed:
                causes.append(why if cube in self.held else f"{cube} never picked")
        return Verdict({"pick": picks, "place": places}, causes)


class Pour(Judge):
    """Pouring tasks: also records the glass while it is held, and whether it was capped, to judge a shake."""

    def __init__(self, cell, board):
        super().__init__(cell, board)
        self.glass: list[tuple[float, np.ndarray, bool]] = []  # (time, position, capped) while held

    def tick(self, now):
        super().tick(now)
        if self.cell.held() == "glass":
            self.glass.append((now, self.cell.object_pose("glass")[0], self.cell.is_capped("glass")))

    def shaking(self) -> tuple[float, float]:
        """Seconds the held glass was shaken (its motion off the moving average above SHAKE_AMPLITUDE),
        and how many of them uncapped."""
        if len(self.glass) < 3:
            return 0.0, 0.0
        t = np.array([g[0] for g in self.glass])
        dt = float(np.median(np.diff(t)))
        p = np.array([g[1] for g in self.glass])
        capped = np.array([g[2] for g in self.glass])
        size = max(3, int(round(SHAKE_WINDOW / dt)))
        shaken = np.linalg.norm(p - uniform_filter1d(p, size, axis=0, mode="nearest"), axis=1) > SHAKE_AMPLITUDE
        return float(shaken.sum() * dt), float((shaken & ~capped).sum() * dt)

    def poured(self, bottle: str) -> int:
        return self.cell.poured(bottle)

    def pour_verdict(self, items) -> tuple[list[bool], list[str]]:
        outcomes, causes = [], []
        spilled = self.cell.spilled
        for item in items:
            bottle, quantity = item["bottle"], float(item["quantity"])
            ok = _quantity_ok(self.poured(bottle), quantity) and spilled == 0
            outcomes.append(ok)
            if not ok:
                causes.append(f"{bottle}: {self.poured(bottle)} poured for {quantity:g} wanted, "
                              f"{spilled} spilled, {self.cell.in_glass} in the glass")
        return outcomes, causes


class PourDrink(Pour):
    def verdict(self, tree_ok):
        bottle = self.board.get("bottle", "bottle_a")
        pours, causes = self.pour_verdict([{"bottle": bottle, "quantity": self.board.get("quantity", 10)}])
        if not _quantity_ok(self.cell.in_glass, float(self.board.get("quantity", 10))):
            pours, causes = [False], causes or [f"{self.cell.in_glass} drops in the glass"]
        placed, why = self.standing(bottle)
        return Verdict({"pick": [bottle in self.held], "pour": pours, "place": [placed]},
                       causes + ([] if placed else [why]))


class PrepareMixture(Pour):
    def verdict(self, tree_ok):
        pours, causes = self.pour_verdict(self.board.get("recipe", []))
        seconds, uncapped = self.shaking()
        shaken = seconds >= SHAKE_TIME and uncapped == 0
        if not shaken:
            causes.append(f"shake: glass {'held' if 'glass' in self.held else 'never held'}, shaken "
                          f"{seconds:.1f} s, {uncapped:.1f} s of it uncapped")
        placed, why = self.standing("glass")
        if not placed:
            causes.append(why)
        return Verdict({"pour": pours, "shake": [shaken], "place": [placed]}, causes)


class Handovers:
    """What the person was given: `given(obj)` holds when `obj` stands with the person, let go, and (a
    container) capped."""

    def given(self, obj: str) -> tuple[bool, str]:
        standing, why = self.standing(obj)
        with_person = self.cell.with_person(obj)
        capped = obj not in CAPS or self.cell.is_capped(obj)
        ok = standing and with_person and capped
        return ok, "" if ok else (why or f"{obj} {'not with the person' if not with_person else 'not capped'}")


class PourDrinkHrc(Handovers, PourDrink):
    def verdict(self, tree_ok):
        verdict = super().verdict(tree_ok)
        bottle = self.board.get("bottle", "bottle_a")
        given, why = self.given(bottle)
        causes = [c for c in verdict.causes if not c.startswith(f"{bottle} not standing")] + ([] if given else [why])
        return Verdict({**verdict.subtasks, "place": [given]}, causes)


class PrepareMixtureHrc(Handovers, PrepareMixture):
    def verdict(self, tree_ok):
        verdict = super().verdict(tree_ok)
        objects = [item["bottle"] for item in self.board.get("recipe", [])] + ["glass"]
        picks = [obj in self.held for obj in objects]
        places, causes = [], [c for c in verdict.causes if not c.startswith("glass not standing")]
        for obj in objects:
            given, why = self.given(obj)
            places.append(given)
            if not given:
                causes.append(why)
        return Verdict({**verdict.subtasks, "pick": picks, "place": places}, causes)


JUDGES = {"pour_drink_hrc": PourDrinkHrc, "prepare_mixture_hrc": PrepareMixtureHrc, "pick_and_place": PickAndPlace, "collect_objects": CollectObjects, "pour_drink": PourDrink,
          "prepare_mixture": PrepareMixture}


def judge_for(task: str):
    for name, cls in JUDGES.items():
        if task == name or task.startswith(name + "_"):
            return cls
    return Judge
