"""Self-collision and table check of planned joint paths: the first sample at which two parts of the xArm6 and
its gripper touch, or come closer than a clearance margin, or a part reaches the table top.

The geometry is the arm's own MJCF (`drivers/sim/assets/xarm6.xml`: capsules, boxes, cylinders) and every
contact comes from MuJoCo's collision routines: `mj_kinematics`, then `mj_collision` over explicit geom
pairs, each with its clearance as its contact margin. The checker's copy of the model differs from the file,
which the simulation uses as it is, in three ways:

- the pairs it collides are listed (`<pair>`) and nothing else collides: in the file the arm's geoms
  (contype 2, conaffinity 5) cannot touch each other, and the base and the wrist camera mount (contype 0)
  touch nothing;
- the table top is a plane, z = 0 in the base frame (the cell's table is in `scene.xml`, not the arm's file);
- body pairs that touch by construction are left out, by one rule (`CollisionChecker.excluded`): those
  nearer than the margin in every one of `SAMPLES` configurations (HOME, then uniform within the joint limits
  and the gripper's range, seeded), and the gripper's own parts with each other (`GRIPPER`: the fingers slide
  in the housing and close on each other). The first are the links on either side of each joint, whose
  capsules meet at the joint's point at any angle, and link3 with link5 (both capsules end at the wrist
  centre). MuJoCo measures a capsule pair between their segments, which share that point, so such a pair
  reads the same overlap at every angle: a fold at a joint shows as the parts beyond it meeting instead (the
  wrist or gripper on the upper arm, the base or link 1; the gripper on the forearm), which are checked.

A path is not collided sample by sample. It is cut into windows of `WINDOWS[0]` samples; a window is clear
when, at its middle sample, no pair is in contact within its clearance plus how far its distance may change
within the window, by a bound on how fast each joint moves the pair's two bodies (`_pair_rates`, written
here: MuJoCo has no routine bounding how far points move with the joints); a window
that is not clear is searched the same way in windows of `WINDOWS[1]` samples, and so on down to single
samples. The first contact found is the one colliding every sample would find.

The same search runs on a model `extended` with other geoms (`drivers.scene_check`'s objects), with pairs
that may touch at some samples (`allowed`): a contact of such a pair counts for nothing in a window where
the pair may touch at every sample.

Thread-safety: MuJoCo's calls release the GIL, so calls from two threads run at once (sharing one MjData
between threads crashed MuJoCo): each call takes a copy of the model (whose pair margins it sets) and an
MjData of its own from a pool, and gives them back.
"""

from __future__ import annotations

import copy
import functools
import queue
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import gripper as gripper_units
from .kinematics import HOME, JOINT_LIMITS
from .robot import TrajectoryRefused

MJCF = Path(__file__).parent / "sim" / "assets" / "xarm6.xml"
# Default clearances (m). Between parts of the arm, 5 mm: a path is checked at its samples, and in the
# demonstrations no point of the arm moves more than 3.5 mm from one sample to the next (100 Hz; the TCP
# 2.3 mm, 3 mm at the 0.3 m/s limit), so a pair 5 mm apart at two neighbouring samples stays over 3 mm apart
# between them, room for the arm's tracking error (a millimetre or two). Above the table, 2 mm: fingertips
# are meant to come near it (the pads reach 13 mm below the TCP: grasping a 40 mm cube at its middle they
# pass 7 to 9 mm above the table) and the table's height in the base frame is known (the base is bolted on).
MARGIN = 0.005
TABLE_MARGIN = 0.002
# Window sizes (samples) of the search, coarse to fine, each a multiple of the next, the last 1
# (bench/collision.py compares choices).
WINDOWS = (32, 8, 1)
GRIPPER = ("link6", "left_finger", "right_finger")
TABLE = "table"
SAMPLES, SEED = 300, 0


@dataclass(frozen=True)
class Contact:
    """Two parts of the arm (or one and the table) in contact or closer than the margin at `sample`."""

    sample: int
    parts: tuple[str, str]   # a body's name, "body/geom" where the geom has a name of its own, or "table"
    point: np.ndarray        # (3,) m in the base frame, midway between the two surfaces
    distance: float          # m between the surfaces, negative where they overlap

    @property
    def bodies(self) -> tuple[str, str]:
        """The bodies of `parts` ("world" for the table)."""
        return tuple("world" if part == TABLE else part.split("/")[0] for part in self.parts)


class CollisionChecker:
    """The self-collision and table check built from `MJCF`, `margin` (m) between parts of the arm and
    `table_margin` (m) above the table top (`table=False`: no table)."""

    def __init__(self, margin: float = MARGIN, table_margin: float = TABLE_MARGIN, table: bool = True):
        import mujoco

        for name, value in (("margin", margin), ("table_margin", table_margin)):
            if not 0.0 <= value <= 0.1:
                raise ValueError(f"{name} {value} m must lie in [0, 0.1] m")
        self._mj, self.margin, self.table_margin, self._table = mujoco, margin, table_margin, table
        m = self._compile(())
        self._nq, self._joints = m.nq, [m.joint(f"joint{i}").qposadr[0] for i in range(1, 7)]
        self._fingers = [m.joint(name).qposadr[0] for name in ("left_finger", "right_finger")]
        self._body = [m.body(b).name for b in m.geom_bodyid]
        self._parts = _parts(m)
        on_table = np.array([part == TABLE for part in self._parts])
        self._threshold = np.where(on_table[:, None] | on_table[None], table_margin, margin)   # (ngeom, ngeom)
        static = m.body_weldid[m.geom_bodyid] == 0
        candidates = [(g1, g2) for g1 in range(m.ngeom) for g2 in range(g1 + 1, m.ngeom)
                      if not (static[g1] and static[g2]) and m.geom_bodyid[g1] != m.geom_bodyid[g2]]
        gripper_pairs = {frozenset((a, b)) for a in GRIPPER for b in GRIPPER if a != b}
        excluded = self._touching_everywhere(self._compile(candidates)) | gripper_pairs
        order = {name: b for b, name in enumerate(m.body(b).name for b in range(m.nbody))}
        self.excluded = tuple(sorted((tuple(sorted(pair, key=order.get)) for pair in excluded),
                                     key=lambda pair: [order[name] for name in pair]))
        self.model = self._compile([(g1, g2) for g1, g2 in candidates
                                    if frozenset((self._body[g1], self._body[g2])) not in excluded])
        self.checked = tuple(dict.fromkeys((self._body[g1], self._body[g2])    # the body pairs checked
                                           for g1, g2 in zip(self.model.pair_geom1, self.model.pair_geom2, strict=True)))
        names = [m.geom(g).name for g in range(m.ngeom)]
        self._pairs = [(names[g1], names[g2], float(margin)) for g1, g2, margin in
                       zip(self.model.pair_geom1, self.model.pair_geom2, self.model.pair_margin, strict=True)]
        self._arm = _Geometry(self.model, self._parts, self._threshold)
        self._rates = self._arm.rates

    def first_contact(self, q, gripper=gripper_units.OPEN, geometry: _Geometry | None = None,
                      allowed: np.ndarray | None = None, place: Callable | None = None) -> Contact | None:
        """The first sample of joint path `q` (M, 6) rad at which two parts are in contact or nearer than
        their margin, the nearest pair there (the one deepest within its margin); None if the path is clear.
        `gripper`: the opening in vendor units (0 closed .. 850 open), one value or one per sample; by default
        open, the fingers spread widest. `geometry`: a model `extended` from the arm's (default the arm's
        own); `allowed` (M, its pairs) bool: the pairs that may touch at each sample (none by default);
        `place(model)`: sets the poses of its geoms on this check's copy of the geometry's model."""
        geometry = self._arm if geometry is None else geometry
        qpos = self._qpos(q, gripper)
        if allowed is not None and allowed.shape != (len(qpos), len(geometry.pair_threshold)):
            raise ValueError(f"allowed is (samples, pairs) = {(len(qpos), len(geometry.pair_threshold))}; "
                             f"got {allowed.shape}")
        moved = np.zeros_like(qpos)   # how far each joint has moved, sample 0 to each
        np.cumsum(np.abs(np.diff(qpos, axis=0)), axis=0, out=moved[1:])
        margins = [geometry.margins(moved, size) for size in WINDOWS]
        # per level, which pair may touch at every sample of each window (a contact of one is no contact)
        allowed = None if allowed is None or not allowed.any() else \
            [np.logical_and.reduceat(allowed, np.arange(0, len(qpos), size), axis=0) for size in WINDOWS]
        model, data = geometry.take()
        try:
            if place is not None:
                place(model)
            return self._search(geometry, model, data, qpos, margins, allowed, 0, range(len(margins[0])))
        finally:
            geometry.pool.put((model, data))

    def touching(self, q, gripper, geometry: _Geometry, place: Callable | None = None) -> np.ndarray:
        """The indices of `geometry`'s pairs nearer than their clearance at joints `q` (6,) and opening
        `gripper` (the arguments of `first_contact` for one configuration)."""
        model, data = geometry.take()
        try:
            if place is not None:
                place(model)
            model.pair_margin[:] = geometry.pair_threshold
            self._collide(model, data, self._qpos(np.asarray(q)[None], np.asarray(gripper).reshape(-1)[:1].reshape(()))[0])
            geom = data.contact.geom
            return np.unique(geometry.pair_index[geom[:, 0], geom[:, 1]]) if data.ncon else np.zeros(0, int)
        finally:
            geometry.pool.put((model, data))

    def extended(self, add: Callable) -> _Geometry:
        """The arm's model (its checked pairs, the table) with what `add(spec)` puts in it: `add` adds geoms
        to the `mujoco.MjSpec` (to the world or to a body of the arm), each named, and returns the pairs to
        check among them and the arm's geoms as (geom name, geom name, clearance m); a part's name in a
        contact is its geom's name (its body's for the arm's unnamed geoms)."""
        spec = self._spec()
        pairs = self._pairs + list(add(spec))
        for a, b, margin in pairs:
            spec.add_pair(geomname1=a, geomname2=b, margin=margin)
        model = spec.compile()
        threshold = np.zeros((model.ngeom, model.ngeom))
        for g1, g2, margin in zip(model.pair_geom1, model.pair_geom2, model.pair_margin, strict=True):
            threshold[g1, g2] = threshold[g2, g1] = margin
        return _Geometry(model, _parts(model), threshold)

    def geom_names(self, body: str) -> list[str]:
        """The names (as `extended` pairs them) of the geoms of the arm's body `body`."""
        m = self.model
        return [m.geom(g).name for g in range(m.ngeom) if self._body[g] == body]

    def check(self, q, gripper=gripper_units.OPEN, t=None) -> None:
        """Raise TrajectoryRefused naming the sample (and its time, given times `t` (M,) s), the two parts,
        the point and the distance of `first_contact(q, gripper)`; nothing if the path is clear."""
        contact = self.first_contact(q, gripper)
        if contact is not None:
            raise self.refusal(contact, t)

    def refusal(self, contact: Contact, t=None) -> TrajectoryRefused:
        """The refusal of a self-collision or a table contact `contact` (see `check`)."""
        (a, b), table = contact.parts, TABLE in contact.parts
        when = "" if t is None else f" (t = {np.asarray(t)[contact.sample]:.3f} s)"
        how = (f"overlap by {-contact.distance * 1000:.1f} mm" if contact.distance < 0
               else f"are {contact.distance * 1000:.1f} mm apart")
        return TrajectoryRefused(
            f"sample {contact.sample}{when}: {'the arm reaches the table' if table else 'self-collision'}: "
            f"{a} and {b} {how} at {np.round(contact.point, 3).tolist()} m "
            f"(clearance {(self.table_margin if table else self.margin) * 1000:g} mm)")

    # -- internals ------------------------------------------------------------------------------------------
    def _spec(self):
        """MJCF as an MjSpec in which nothing collides but explicit pairs, every geom named, with the table."""
        mj = self._mj
        spec = mj.MjSpec.from_file(str(MJCF))
        for geom in spec.geoms:
            geom.contype, geom.conaffinity, geom.name = 0, 0, geom.name or geom.parent.name
        if self._table:
            spec.worldbody.add_geom(name=TABLE, type=mj.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], contype=0, conaffinity=0)
        return spec

    def _compile(self, pairs):
        """The model from MJCF colliding exactly `pairs` (geom ids), with the table if asked for."""
        spec = self._spec()
        names = [geom.name for geom in spec.geoms]
        for g1, g2 in pairs:
            spec.add_pair(geomname1=names[g1], geomname2=names[g2], margin=self._threshold[g1, g2])
        return spec.compile()

    def _qpos(self, q, gripper) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != 6 or not len(q) or not np.isfinite(q).all():
            raise ValueError(f"a joint path is (M, 6) finite joint angles (rad), M >= 1; got shape {q.shape}")
        g = np.asarray(gripper, dtype=float)
        if g.shape not in ((), (len(q),)) or not np.all((g >= gripper_units.CLOSED) & (g <= gripper_units.OPEN)):
            raise ValueError(f"gripper is one opening or one per sample in {gripper_units.RANGE}; got {g!r}")
        qpos = np.zeros((len(q), self._nq))
        qpos[:, self._joints] = q
        qpos[:, self._fingers] = (gripper_units.to_metres(g) / 2 * np.ones(len(q)))[:, None]
        return qpos

    def _search(self, geometry, model, data, qpos, margins, allowed, level: int, windows) -> Contact | None:
        """The first contact in `windows` of WINDOWS[level] samples (see the module's docstring), the contacts
        of pairs `allowed` over a whole window left out."""
        size, m = WINDOWS[level], len(qpos)
        for w in windows:
            model.pair_margin[:] = margins[level][w]
            mid = (w * size + min((w + 1) * size, m) - 1) // 2
            self._collide(model, data, qpos[mid])
            if not data.ncon:
                continue
            geom = data.contact.geom
            counted = np.ones(len(geom), bool) if allowed is None else \
                ~allowed[level][w, geometry.pair_index[geom[:, 0], geom[:, 1]]]
            if not counted.any():
                continue
            if size == 1:   # the margins are the clearances: each contact is one
                k = int(np.argmin(np.where(counted, data.contact.dist - geometry.threshold[geom[:, 0], geom[:, 1]],
                                           np.inf)))
                return Contact(mid, (geometry.parts[geom[k, 0]], geometry.parts[geom[k, 1]]),
                               data.contact.pos[k].copy(), float(data.contact.dist[k]))
            finer = WINDOWS[level + 1]   # the finer windows covering this one's samples, the last maybe short
            found = self._search(geometry, model, data, qpos, margins, allowed, level + 1,
                                 range(w * size // finer, -(-min((w + 1) * size, m) // finer)))
            if found is not None:
                return found
        return None

    def _collide(self, model, data, qpos: np.ndarray) -> None:
        data.qpos[:] = qpos
        self._mj.mj_kinematics(model, data)
        self._mj.mj_collision(model, data)

    def _touching_everywhere(self, model) -> set[frozenset[str]]:
        """Body pairs nearer than the margin in each of SAMPLES configurations (see the module's docstring)."""
        rng = np.random.default_rng(SEED)
        q = np.vstack([HOME, rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1], (SAMPLES - 1, 6))])
        g = np.append(gripper_units.OPEN, rng.uniform(gripper_units.CLOSED, gripper_units.OPEN, SAMPLES - 1))
        data, pairs = self._mj.MjData(model), None
        for row in self._qpos(q, g):
            self._collide(model, data, row)
            found = {frozenset((self._body[g1], self._body[g2])) for g1, g2 in data.contact.geom}
            pairs = found if pairs is None else pairs & found
        return pairs


class _Geometry:
    """A compiled collision model of `CollisionChecker`: each geom's part name, the pairs' clearances
    (`threshold` (ngeom, ngeom), `pair_threshold` (pairs,)) and rate bounds, and a pool of (model copy, MjData)
    so that threads never share one (see the module's docstring)."""

    def __init__(self, model, parts: list[str], threshold: np.ndarray):
        import mujoco

        self.model, self.parts, self.threshold, self._mj = model, parts, threshold, mujoco
        self.pair_threshold = model.pair_margin.copy()
        self.pair_index = np.full((model.ngeom, model.ngeom), -1)   # geom ids -> their pair's index
        self.pair_index[model.pair_geom1, model.pair_geom2] = self.pair_index[model.pair_geom2, model.pair_geom1] = \
            np.arange(model.npair)
        self.rates = _pair_rates(model)
        self.pool: queue.SimpleQueue = queue.SimpleQueue()

    def take(self):
        try:
            return self.pool.get_nowait()
        except queue.Empty:
            return copy.copy(self.model), self._mj.MjData(self.model)

    def margins(self, moved: np.ndarray, size: int) -> np.ndarray:
        """The pairs' margins (windows, pairs) for windows of `size` samples: each pair's clearance plus how far
        its distance may change between the window's middle sample and any other of it."""
        if size == 1:
            return np.broadcast_to(self.pair_threshold, (len(moved), len(self.pair_threshold)))
        start = np.arange(0, len(moved), size)
        end = np.minimum(start + size, len(moved)) - 1
        mid = (start + end) // 2
        return self.pair_threshold + np.maximum((moved[end] - moved[mid]) @ self.rates.T,
                                                (moved[mid] - moved[start]) @ self.rates.T)


def _parts(model) -> list[str]:
    """Each geom's part name: the geom's name where it differs from its body's (as "body/geom" on the arm),
    else the body's; the table's and the world's other geoms by their own names."""
    body = [model.body(b).name for b in model.geom_bodyid]
    return [name if name in (TABLE, b) or b == "world" else f"{b}/{name}"
            for name, b in ((model.geom(g).name, body[g]) for g in range(model.ngeom))]


def _pair_rates(model) -> np.ndarray:
    """Rates (pairs, nq) for the model's geom pairs: moving the joints by dq along a straight line changes the
    distance of a pair by at most |dq| @ its rates.

    A pair's rates sum, over the joints between its two bodies and their lowest common ancestor (the others
    move both alike), how far a point of either body's geoms can move per unit of the joint: 1 for a slide;
    for a hinge (m/rad), how far such a point can be from its anchor, by the triangle inequality along the
    chain of body offsets (a slide at its full travel)."""
    parent, adr = model.body_parentid, model.jnt_qposadr
    own = np.zeros(model.nbody)      # how far from its origin a point of a body's own geoms can be
    np.maximum.at(own, model.geom_bodyid, np.linalg.norm(model.geom_pos, axis=1) + model.geom_rbound)
    slide = np.zeros(model.nbody)
    np.add.at(slide, model.jnt_bodyid, np.where(model.jnt_type == 2, np.abs(model.jnt_range).max(axis=1), 0.0))

    def ancestors(b):
        return [b] + ([] if b == 0 else ancestors(parent[b]))

    def rates_to(b, top):   # how far points of b's geoms move per unit of each joint below `top`
        rates, far = np.zeros(model.nq), own[b]
        while b != top:
            for j in np.nonzero(model.jnt_bodyid == b)[0]:
                rates[adr[j]] = 1.0 if model.jnt_type[j] == 2 else np.linalg.norm(model.jnt_pos[j]) + far
            far += np.linalg.norm(model.body_pos[b]) + slide[b]
            b = parent[b]
        return rates

    @functools.cache
    def body_pair(b1, b2):
        top = next(a for a in ancestors(b1) if a in ancestors(b2))
        return rates_to(b1, top) + rates_to(b2, top)

    body = model.geom_bodyid
    return np.array([body_pair(body[g1], body[g2]) for g1, g2 in zip(model.pair_geom1, model.pair_geom2, strict=True)])


@functools.cache
def shared() -> CollisionChecker:
    """The checker with the default margins, built on first use (two threads racing may each build one:
    both are the same check)."""
    return CollisionChecker()
