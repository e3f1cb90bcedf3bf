"""The predicates of a tree's `expect:` section, evaluated from the simulator's ground truth.

Each predicate is a class registered under its name with the arguments it takes. It is built once per
trial on the cell (`tick(now)` then runs every tick, for what must be watched while it happens: what
the gripper held, the shaking of a capped glass) and rules at the end (`result()`: ok, and the cause when
not). `build(expectation, cell, board)` resolves `{key}` references against the trial's blackboard
(the tree's entries and the `--set` overrides) and checks the arguments, naming the file, the line and
the predicate of a bad one.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Rotation

from ..sim.liquid import ML_PER_DROP
from ..sim.names import CAPS
from .expectations import SPECS, TARGETS, Arg, arguments

SHAKE_WINDOW = 0.4       # s: the glass's held motion minus its moving average over this is the shaking
SHAKE_AMPLITUDE = 0.002  # m: ... and it is being shaken while that exceeds this
SHAKE_GAP = 0.25         # s: shaking this close in time is one shake (a half period at the demos' 2 Hz)
SUPPORT_COS = np.cos(np.radians(45))   # `on_top_of`: a supporting contact's normal within this of vertical
WITH_PERSON = 0.08       # m: an object this close (horizontally) to the person's corner is theirs
INSERTED_TILT = 3.0      # deg: `inserted`: the peg's axis this close to the hole's
# Where an object counts as on/in a target, in the target's frame: (half x, half y, z min, z max), m. In
# the basket, up to 0.14: a cube resting on two others within its walls is in it (its top above the rim).
TARGET_BOXES = {"tray": (0.10, 0.075, 0.005, 0.06), "basket": (0.095, 0.07, 0.0, 0.14)}
assert tuple(TARGET_BOXES) == TARGETS


class Predicate:
    """A check on the cell: `tick(now)` every tick, `result()` -> (ok, cause) at the end."""

    args: ClassVar[dict[str, Arg]] = {}
    doc: ClassVar[str] = ""

    def __init__(self, cell, services: dict | None = None, **args):
        self.cell, self.services = cell, services or {}
        self.running: frozenset[str] = frozenset()   # the learned skills running now (set by the judge)
        self.__dict__.update(args)

    def tick(self, now: float) -> None:
        pass

    def result(self) -> tuple[bool, str]:
        raise NotImplementedError

    # -- ground truth shared by several predicates -------------------------------------------------------
    def let_go(self, name: str) -> bool:
        return self.cell.held() != name

    def where(self, name: str) -> list[float]:
        return np.round(self.cell.object_pose(name)[0], 3).tolist()


PREDICATES: dict[str, type[Predicate]] = {}


def predicate(name: str):
    """Class decorator: register a Predicate subclass as the predicate `name` of SPECS (its arguments and
    doc, which `validate` checks without MuJoCo)."""
    def register(cls):
        cls.args, cls.doc = SPECS[name].args, SPECS[name].doc
        PREDICATES[name] = cls
        return cls
    return register


@predicate("held")
class Held(Predicate):

    def __init__(self, cell, services=None, **args):
        super().__init__(cell, services, **args)
        self.seen = False

    def tick(self, now):
        self.seen = self.seen or self.cell.held() == self.object

    def result(self):
        return self.seen, "" if self.seen else f"{self.object} never held"


@predicate("placed")
class Placed(Predicate):

    def result(self):
        p, _ = self.cell.object_pose(self.object)
        tp, tq = self.cell.object_pose(self.target)
        local = Rotation.from_quat(tq).inv().apply(p - tp)
        hx, hy, z0, z1 = TARGET_BOXES[self.target]
        inside = abs(local[0]) < hx and abs(local[1]) < hy and z0 < local[2] < z1
        if inside and self.let_go(self.object):
            return True, ""
        return False, f"{self.object} not {'let go' if inside else f'on/in the {self.target}'} (at {self.where(self.object)})"


@predicate("near")
class Near(Predicate):

    def __init__(self, cell, services=None, **args):
        super().__init__(cell, services, **args)
        self.start = cell.object_pose(self.object)[0].copy()   # the judge is built before the run

    def result(self):
        p = self.cell.object_pose(self.object)[0]
        ref = self.start if self.of == "start" else self.cell.object_pose(self.of)[0]
        off = float(np.linalg.norm(p[:2] - ref[:2]))
        ok = off <= self.within and self.let_go(self.object)
        what = "where it stood" if self.of == "start" else f"the {self.of}"
        return ok, "" if ok else f"{self.object} {1000 * off:.0f} mm from {what} (within {1000 * self.within:.0f} " \
                                 f"mm{'' if self.let_go(self.object) else ', and still held'})"


@predicate("upright")
class Upright(Predicate):

    def result(self):
        p, q = self.cell.object_pose(self.object)
        # a cube (a box geom with three equal sides, its origin at its centre) stands on any face: its axis
        # nearest the vertical counts, and its base is a half side below its origin
        half = _cube_half_side(self.cell.model, self.object)
        axes = np.vstack([np.eye(3), -np.eye(3)]) if half else np.array([[0, 0, 1.0]])
        p = p - [0.0, 0.0, half or 0.0]
        up = float(np.max(Rotation.from_quat(q).apply(axes)[:, 2]))
        tilt = float(np.degrees(np.arccos(np.clip(up, -1, 1))))
        ok = tilt < self.degrees and (not self.on_table or abs(p[2]) < 0.01) and self.let_go(self.object)
        where = "on the table, " if self.on_table else ""
        return ok, "" if ok else f"{self.object} not standing {where}let go (at {self.where(self.object)}, " \
                                 f"tilted {tilt:.0f} deg)"


@predicate("on_top_of")
class OnTopOf(Predicate):

    def result(self):
        touching = _contacts(self.cell, self.object, self.support)
        resting = [n for point, n in touching if abs(n[2]) > SUPPORT_COS and point[2] < self.cell.object_pose(self.object)[0][2]]
        ok = bool(resting) and self.let_go(self.object)
        if ok:
            return True, ""
        why = "not let go" if resting else "touches it only from the side or below" if touching else "does not touch it"
        return False, f"{self.object} not on the {self.support}: {why} (at {self.where(self.object)})"


@predicate("inside")
class Inside(Predicate):

    def result(self):
        p, _ = self.cell.object_pose(self.object)
        cp, cq = self.cell.object_pose(self.container)
        local = Rotation.from_quat(cq).inv().apply(p - cp)
        lo, hi = _body_box(self.cell.model, self.container)
        inside = bool(np.all(local >= lo) and np.all(local <= hi))
        if inside and self.let_go(self.object):
            return True, ""
        return False, f"{self.object} not {'let go' if inside else f'inside the {self.container}'} (at " \
                      f"{self.where(self.object)})"


@predicate("inserted")
class Inserted(Predicate):

    def result(self):
        depth, off, tilt = self.cell.insertion(self.object, self.into)
        ok = depth >= self.depth and off <= self.off and tilt <= INSERTED_TILT and self.let_go(self.object)
        if ok:
            return True, ""
        held = "" if self.let_go(self.object) else ", and still held"
        return False, (f"{self.object} not in the hole of {self.into}: {1000 * depth:.1f} mm in (at least "
                       f"{1000 * self.depth:.0f}), {1000 * off:.1f} mm off its axis (at most {1000 * self.off:.0f}), "
                       f"tilted {tilt:.1f} deg{held} (at {self.where(self.object)})")


def _body_ids(model, name: str) -> set[int]:
    """Body `name` and the bodies below it in the kinematic tree (a bottle's cap is not below the bottle)."""
    root = model.body(name).id
    ids, found = {root}, True
    while found:
        found = False
        for b in range(model.nbody):
            if b not in ids and model.body_parentid[b] in ids:
                ids.add(b)
                found = True
    return ids


def _contacts(cell, a: str, b: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The contacts between the geoms of bodies `a` and `b` as (point, unit normal pointing from b to a)."""
    model, data = cell.model, cell.data
    a_ids, b_ids = _body_ids(model, a), _body_ids(model, b)
    out = []
    for c in data.contact[:data.ncon]:
        b1, b2 = int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])
        normal = np.asarray(c.frame[:3], float)   # MuJoCo: the normal points from geom1 to geom2
        if b1 in b_ids and b2 in a_ids:
            out.append((np.asarray(c.pos, float).copy(), normal))
        elif b1 in a_ids and b2 in b_ids:
            out.append((np.asarray(c.pos, float).copy(), -normal))
    return out


def _body_box(model, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the box, in body `name`'s frame, around its colliding geoms (MuJoCo's geom_aabb)."""
    corners = []
    body = model.body(name)
    for g in range(int(body.geomadr[0]), int(body.geomadr[0]) + int(body.geomnum[0])):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue   # a tag quad or another decoration
        centre, half = model.geom_aabb[g][:3], model.geom_aabb[g][3:]
        box = centre + half * np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        q = model.geom_quat[g]   # wxyz
        corners.append(Rotation.from_quat([q[1], q[2], q[3], q[0]]).apply(box) + model.geom_pos[g])
    if not corners:
        raise ValueError(f"the body '{name}' has no collision geometry")
    points = np.vstack(corners)
    return points.min(axis=0), points.max(axis=0)


def _cube_half_side(model, name: str) -> float | None:
    """Half the side of body `name` when its first geom is a box with three equal sides, else None."""
    geom = int(model.body(name).geomadr[0])
    if geom < 0:   # a body without geoms of its own
        return None
    size = model.geom_size[geom]
    cube = int(model.geom_type[geom]) == int(mujoco.mjtGeom.mjGEOM_BOX) and bool(np.allclose(size, size[0]))
    return float(size[0]) if cube else None


def _within(value: float, wanted: float, tolerance: float) -> bool:
    return abs(value - wanted) <= tolerance * wanted


def _ml(drops: int) -> str:
    """A count of the simulated liquid's drops in mL, the drops beside it."""
    return f"{drops * ML_PER_DROP:.0f} mL ({drops} drops)"


@predicate("poured")
class Poured(Predicate):

    def result(self):
        drops = self.cell.poured(self.bottle)   # from its own fill level (randomised cells vary it)
        ok = _within(drops * ML_PER_DROP, self.quantity, self.tolerance)
        return ok, "" if ok else f"{self.bottle}: {_ml(drops)} poured for {self.quantity:g} mL wanted"


@predicate("contains")
class Contains(Predicate):

    def result(self):
        ok = _within(self.cell.in_glass * ML_PER_DROP, self.quantity, self.tolerance)
        return ok, "" if ok else f"{_ml(self.cell.in_glass)} in the {self.container} for {self.quantity:g} mL wanted"


@predicate("not_spilled")
class NotSpilled(Predicate):

    def result(self):
        ok = self.cell.spilled * ML_PER_DROP <= self.max
        return ok, "" if ok else f"{_ml(self.cell.spilled)} spilled"


@predicate("capped")
class Capped(Predicate):

    def result(self):
        ok = self.cell.is_capped(self.container)
        return ok, "" if ok else f"{self.container} not capped"


@predicate("shaken")
class Shaken(Predicate):

    def __init__(self, cell, services=None, **args):
        super().__init__(cell, services, **args)
        self.samples: list[tuple[float, np.ndarray, bool]] = []  # (time, position, capped) while held

    def tick(self, now):
        if self.cell.held() == self.object:
            capped = self.cell.is_capped(self.object) if self.object in CAPS else True
            self.samples.append((now, self.cell.object_pose(self.object)[0], capped, self.like in self.running))

    def shake(self) -> np.ndarray:
        """Indices of the samples of the held object's shake: off their moving average by more than
        SHAKE_AMPLITUDE, and while skill `like` ran (given one), else in the longest burst of such samples
        (gaps under SHAKE_GAP bridged: a transport before it is a separate burst)."""
        if len(self.samples) < 3:
            return np.array([], int)
        t = np.array([s[0] for s in self.samples])
        p = np.array([s[1] for s in self.samples])
        size = max(3, int(round(SHAKE_WINDOW / float(np.median(np.diff(t))))))
        shaken = np.flatnonzero(np.linalg.norm(p - uniform_filter1d(p, size, axis=0, mode="nearest"), axis=1)
                                > SHAKE_AMPLITUDE)
        if self.like or not len(shaken):
            return np.array([i for i in shaken if self.samples[i][3]], int)
        return max(np.split(shaken, np.flatnonzero(np.diff(t[shaken]) > SHAKE_GAP) + 1), key=len)

    def shaking(self) -> tuple[float, float]:
        """Seconds the held object was shaken in its longest shake, and how many of them uncapped."""
        shake = self.shake()
        if not len(shake):
            return 0.0, 0.0
        dt = float(np.median(np.diff([s[0] for s in self.samples])))
        return float(len(shake) * dt), float(sum(not self.samples[i][2] for i in shake) * dt)

    def result(self):
        if self.like and sum(s[3] for s in self.samples) < 3:
            return False, f"{self.object} not shaken by skill '{self.like}' (it never ran while it was held)"
        seconds, uncapped = self.shaking()
        ok = seconds >= self.seconds and (not self.capped or uncapped == 0)
        if not ok:
            return False, (f"{self.object} {'held' if self.samples else 'never held'}, shaken {seconds:.1f} s, "
                           f"{uncapped:.1f} s of it uncapped")
        return self.like_demos() if self.like else (True, "")

    def like_demos(self) -> tuple[bool, str]:
        """The held object's oscillation while skill `like` ran (the tree's shake: the transport around it
        is not measured) against that skill's demonstrations, both measured by the skills service's
        `measure_oscillation` (one definition for the learners' tables and this judge)."""
        library = self.services.get("skills")
        if library is None:
            return False, f"shaken like '{self.like}': no skills service to read its demonstrations"
        during = [s for s in self.samples if s[3]]
        f_demo, a_demo = library.oscillation(self.like)
        t = np.array([s[0] for s in during])
        p = np.array([s[1] for s in during])
        uniform = np.arange(t[0], t[-1], float(np.median(np.diff(t))))
        f, a = library.measure_oscillation(uniform, np.stack([np.interp(uniform, t, p[:, k]) for k in range(3)], 1))
        off = [f"{name} {got:.{digits}f} {unit} against the demos' {want:.{digits}f}"
               for name, got, want, unit, digits in (("frequency", f, f_demo, "Hz", 2),
                                                     ("amplitude", a * 1e3, a_demo * 1e3, "mm", 1))
               if not _within(got, want, self.tolerance)]
        return not off, "" if not off else f"{self.object} shaken unlike '{self.like}' ({'; '.join(off)}; tolerance " \
                                           f"{self.tolerance:.0%})"


@predicate("with_person")
class WithPerson(Predicate):

    def result(self):
        ok = self.cell.with_person(self.object)
        return ok, "" if ok else f"{self.object} not with the person (at {self.where(self.object)})"


# -- building predicates from a tree's expectations ---------------------------------------------------------
def build(expectation, cell, board: dict[str, Any], services: dict | None = None) -> list[Predicate]:
    """The predicates of one expectation (`arguments`), on `cell`, reading `services` (the backend's)
    where they need one."""
    name, sets = arguments(expectation, board)
    return [PREDICATES[name](cell, services, **values) for values in sets]
