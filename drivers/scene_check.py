"""The check of a joint path against the cell as the robot knows it: the table, the objects vision located
(boxes and cylinders of their glossary sizes), the object in the gripper and the arm itself.

One MuJoCo model holds it all: the arm's collision geometry and the table (`drivers.collision`, whose
self-collision pairs and windowed search it reuses), a world geom per located object and, for an object in
the gripper, a geom on a body fixed to link6 where the object sat relative to the TCP when the gripper
closed on it. Its pairs are the arm's own, every part of the arm (link1 to the fingers) with every
obstacle (`OBJECT_MARGIN` apart), and the held object with the obstacles, the table (`TABLE_MARGIN`) and the
arm's links other than the gripper that holds it. The clearance from an object is smaller than between the
arm's own parts (`collision.MARGIN`, which also covers the spacing of samples): the windowed search bounds
what happens between samples, so it only has to hold the arm's tracking error (a millimetre or two); at
5 mm the fingers were refused passing 3.7 mm from a cube beside the one picked (level 2). An obstacle no
taller than `FLAT` (the tray) is kept as far from as the table, `TABLE_MARGIN`: it is a raised part of the
table top, which the fingertips are meant to come near (a cube picked beside the tray). Models are built
once per set of shapes (and held pose); the obstacles' poses are set on each check's copy.

Intended contacts, the rules (`allowed`), each for the samples where it holds; every other contact is a
collision:

- grasp and release (PICK, PLACE, a MoveTo into a grasp or out of one): an obstacle whose box, grown by
  `REACH` on every side, holds the TCP at the motion's first or last sample is that end's target; the
  fingers (not the gripper's housing) may touch it at the samples where the TCP is inside that grown box,
  and so may the held object where the TCP is over the target's footprint at that end (put on or into it,
  lifted off it; not beside it): the fingers close on the object being picked, the held object comes down
  on the place target's surface (or into the basket), the fingers leave what they let go;
- pouring: holding an object, the held object may touch an obstacle the motion ends over (the TCP's last
  position within its footprint grown by `REACH`, above it) at the samples where the TCP is over that
  footprint: the bottle tipped over the glass under the pour;
- lifting off and setting down: the held object may touch the table at the samples where the TCP is within
  `SETTLE` of where the motion starts or ends;
- leaving: what the arm or the held object already touches at the motion's first sample (by the scene as
  known: the arm is there) it may touch at the samples where the TCP is within `SETTLE` of where it starts;
- the held object never collides with the gripper holding it.

A refusal (`SceneCollision`, a TrajectoryRefused) names the sample and its time, the part of the arm (or
the held object), the obstacle by its glossary name, the point of contact in the base frame in mm and the
distance; a self-collision or a table contact is refused as `drivers.collision` words it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from . import collision
from .collision import GRIPPER, TABLE, TABLE_MARGIN
from .kinematics import TCP_OFFSET
from .robot import TrajectoryRefused

REACH = 0.03    # m: an end's target is an obstacle whose box grown by this holds the TCP there
SETTLE = 0.03   # m: how far from its ends the held object may touch the table (from its start, what it touches there)
ARM = ("link1", "link2", "link3", "link4", "link5", *GRIPPER)   # the bodies that move
FINGERS = ("left_finger", "right_finger")
FLAT = 0.02     # m: an obstacle no taller than this is kept TABLE_MARGIN away, as the table is
OBJECT_MARGIN = 0.003   # m: the clearance between the arm (or the held object) and an object


@dataclass(frozen=True)
class Obstacle:
    """An object as the check models it: a `shape` ("box": `width` along its x, `depth` (default `width`)
    along its y, `height` tall, or "cylinder": `width` across, `height` tall) centred at `position` (3,) m with
    `orientation` (4,) xyzw, both in the base frame, or for the held object in the TCP frame."""

    name: str
    shape: str
    width: float
    height: float
    position: np.ndarray
    orientation: np.ndarray
    depth: float | None = None

    @property
    def size(self) -> tuple[float, float, float]:
        """The box's sides (m), or the cylinder's diameter twice and height."""
        return self.width, self.width if self.depth is None or self.shape == "cylinder" else self.depth, self.height

    def __post_init__(self):
        if self.shape not in ("box", "cylinder") or not (self.width > 0 and self.height > 0):
            raise ValueError(f"obstacle {self.name}: a box or a cylinder of positive size, got {self.shape} "
                             f"{self.width} x {self.height} m")

    def inside(self, points: np.ndarray, grow: float, footprint: bool = False) -> np.ndarray:
        """Which `points` (M, 3) base frame lie in the shape grown by `grow` m on every side (with `footprint`:
        over or under it, whatever their height)."""
        local = (np.asarray(points, float) - self.position) @ self._rotation   # the points in its frame
        half = np.array(self.size[:2]) / 2 + grow
        across = (np.hypot(local[:, 0], local[:, 1]) <= half[0] if self.shape == "cylinder"
                  else np.all(np.abs(local[:, :2]) <= half, axis=1))
        return across if footprint else across & (np.abs(local[:, 2]) <= self.height / 2 + grow)

    @functools.cached_property
    def _rotation(self) -> np.ndarray:
        return Rotation.from_quat(self.orientation).as_matrix()

    def key(self) -> tuple:
        """What its model geom depends on (not its pose, set on each check)."""
        return (self.name, self.shape, *(round(x, 4) for x in self.size))


@dataclass(frozen=True)
class Scene:
    """The cell as the robot knows it: the located `obstacles`, the `held` object (pose in the TCP frame) and
    the gripper's opening (vendor units) to check a trajectory without a gripper column with (None: open)."""

    obstacles: tuple[Obstacle, ...] = ()
    held: Obstacle | None = None
    gripper: float | None = None

    def names(self) -> list[str]:
        return [o.name for o in self.obstacles]


MAX_OBSTACLES = 64   # a scene from the bus with more is refused (the default cell has 11 objects)


def to_message(scene: Scene) -> dict:
    """The scene as JSON data (what `RemoteRobot.execute` sends with a trajectory)."""
    def obstacle(o: Obstacle) -> dict:
        return {"name": o.name, "shape": o.shape, "width": o.width, "height": o.height, "depth": o.depth,
                "position": np.asarray(o.position, float).tolist(), "orientation": np.asarray(o.orientation, float).tolist()}
    return {"obstacles": [obstacle(o) for o in scene.obstacles], "held": None if scene.held is None else obstacle(scene.held),
            "gripper": scene.gripper}


def from_message(data) -> Scene:
    """A Scene from `to_message`'s data, as a served driver receives it; ValueError saying what is wrong."""
    def number(value, what: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) \
                or (positive and not 0 < value <= 2.0):
            raise ValueError(f"scene: {what} must be a finite number{' in (0, 2] m' if positive else ''}, got {value!r}")
        return float(value)

    def vector(value, n: int, what: str) -> np.ndarray:
        if not isinstance(value, list) or len(value) != n:
            raise ValueError(f"scene: {what} must be a list of {n} numbers, got {value!r}")
        return np.array([number(v, what) for v in value])

    def obstacle(o) -> Obstacle:
        if not isinstance(o, dict) or not isinstance(o.get("name"), str) or len(o["name"]) > 64:
            raise ValueError(f"scene: an obstacle must be a mapping with a name (at most 64 characters), got {o!r:.80}")
        where = f"obstacle {o['name']}"
        if o.get("shape") not in ("box", "cylinder"):
            raise ValueError(f"scene: {where}: shape must be box or cylinder, got {o.get('shape')!r}")
        quat = vector(o.get("orientation"), 4, f"{where} orientation")
        if not np.isclose(np.linalg.norm(quat), 1.0, atol=1e-3):
            raise ValueError(f"scene: {where}: orientation must be a unit quaternion (xyzw)")
        return Obstacle(o["name"], o["shape"], number(o.get("width"), f"{where} width", True),
                        number(o.get("height"), f"{where} height", True), vector(o.get("position"), 3, f"{where} position"),
                        quat, None if o.get("depth") is None else number(o["depth"], f"{where} depth", True))

    if not isinstance(data, dict) or not isinstance(data.get("obstacles", []), list):
        raise ValueError("scene: a mapping with a list of obstacles")
    if len(data.get("obstacles", [])) > MAX_OBSTACLES:
        raise ValueError(f"scene: at most {MAX_OBSTACLES} obstacles, got {len(data['obstacles'])}")
    gripper = data.get("gripper")
    return Scene(tuple(obstacle(o) for o in data.get("obstacles", [])),
                 None if data.get("held") is None else obstacle(data["held"]),
                 None if gripper is None else number(gripper, "gripper"))


class SceneCollision(TrajectoryRefused):
    """A motion that would touch an obstacle: `obstacle` (its glossary name), `part` (of the arm, or the held
    object), `point` (3,) m base frame, `time` s of the sample and `share` its share of the motion's
    duration, `top` the obstacle's highest point (m; None for the table or the arm the held object meets)."""

    def __init__(self, message: str, obstacle: str, part: str, point: np.ndarray, time: float, share: float,
                 top: float | None):
        super().__init__(message)
        self.obstacle, self.part, self.point, self.time, self.share, self.top = obstacle, part, point, time, share, top


@dataclass(frozen=True)
class _Model:
    """A compiled scene geometry and what each of its pairs is: (arm body or "held", obstacle name or
    "table") for the scene's pairs, None for the arm's own."""

    geometry: object
    roles: list
    obstacle_geoms: dict   # obstacle name -> geom id


def check(q: np.ndarray, opening, t: np.ndarray, position: np.ndarray, scene: Scene) -> None:
    """Refuse joint path `q` (M, 6) (TCP positions `position` (M, 3), times `t` (M,), gripper `opening` one
    value or (M,)) if it touches `scene` other than by the rules (SceneCollision), or itself or the table
    (TrajectoryRefused as `drivers.collision` words it)."""
    checker = collision.shared()
    model = _model(tuple(o.key() for o in scene.obstacles), _held_key(scene.held))
    position = np.asarray(position, float)
    allowed = allowed_contacts(model.roles, position, scene)
    place = functools.partial(_place, model, scene)
    leaving = [i for i in checker.touching(q[0], opening, model.geometry, place) if model.roles[i] is not None]
    allowed[:, leaving] |= (np.linalg.norm(position - position[0], axis=1) <= SETTLE)[:, None]
    contact = checker.first_contact(q, opening, model.geometry, allowed, place)
    if contact is None:
        return
    held = None if scene.held is None else _held_name(scene.held)
    if not set(contact.parts) & {*scene.names(), held}:
        raise checker.refusal(contact, t)
    a, b = contact.parts   # made b the obstacle: a located object, the table, or the arm the held object meets
    if a in (*scene.names(), TABLE) or b == held:
        a, b = b, a
    flat = b == TABLE or any(o.name == b and o.height <= FLAT for o in scene.obstacles)
    clearance = TABLE_MARGIN if flat else OBJECT_MARGIN
    how = (f"overlap by {-contact.distance * 1000:.1f} mm" if contact.distance < 0
           else f"{contact.distance * 1000:.1f} mm apart")
    t = np.asarray(t)
    time = float(t[contact.sample])
    point = np.round(contact.point * 1000).astype(int).tolist()
    top = next((o.position[2] + abs(Rotation.from_quat(o.orientation).apply([0, 0, o.height / 2])[2])
                for o in scene.obstacles if o.name == b), None)
    raise SceneCollision(
        f"sample {contact.sample} (t = {time:.3f} s): {'' if a == held else 'the arm: '}{a} would touch {b} at "
        f"{point} mm in the base frame ({how}, clearance {clearance * 1000:g} mm)", b, a, contact.point, time,
        (time - t[0]) / max(t[-1] - t[0], 1e-9), top)


def allowed_contacts(roles: list, position: np.ndarray, scene: Scene) -> np.ndarray:
    """(M, pairs) bool: which pair may touch at which sample, by the rules of the module's docstring."""
    ends = position[[0, -1]]
    near_end = np.minimum(np.linalg.norm(position - ends[0], axis=1),
                          np.linalg.norm(position - ends[1], axis=1)) <= SETTLE
    grasp, put, pour = {}, {}, {}   # obstacle name -> the samples where the fingers / the held object may touch it
    for o in scene.obstacles:
        target = o.inside(ends, REACH)
        if target.any():
            grasp[o.name] = o.inside(position, REACH)
            if (target & o.inside(ends, 0.0, footprint=True)).any() and scene.held is not None:
                put[o.name] = grasp[o.name]
        if scene.held is not None and o.inside(ends[1:], REACH, footprint=True)[0] and \
                ends[1, 2] > o.position[2] + o.height / 2:
            pour[o.name] = o.inside(position, REACH, footprint=True)
    never = np.zeros(len(position), bool)
    columns = []
    for role in roles:
        part, other = role or (None, None)
        if part == "held" and other == TABLE:
            columns.append(near_end)
        elif part == "held":
            columns.append(put.get(other, never) | pour.get(other, never))
        elif part in FINGERS:
            columns.append(grasp.get(other, never))
        else:
            columns.append(never)
    return np.stack(columns, axis=1)


def _held_name(held: Obstacle) -> str:
    return f"{held.name} (held)"


def _held_key(held: Obstacle | None):
    if held is None:
        return None
    return (*held.key(), *np.round(held.position, 3), *np.round(held.orientation, 2))


@functools.lru_cache(maxsize=16)
def _model(obstacles: tuple, held: tuple | None) -> _Model:
    """The scene model for obstacle keys `obstacles` and a held key (see the module's docstring)."""
    import mujoco

    checker = collision.shared()
    arm = {body: checker.geom_names(body) for body in ARM}
    roles: dict = {}   # frozenset of two geom names -> role (MuJoCo orders the pairs its own way)
    geoms: list[str] = []

    def add_geom(parent, name, shape, width, depth, height, pos=(0, 0, 0), quat=(1, 0, 0, 0)):
        kind, size = ((mujoco.mjtGeom.mjGEOM_CYLINDER, [width / 2, height / 2, 0]) if shape == "cylinder" else
                      (mujoco.mjtGeom.mjGEOM_BOX, [width / 2, depth / 2, height / 2]))
        parent.add_geom(name=name, type=kind, size=size, pos=list(pos), quat=list(quat), contype=0, conaffinity=0)

    def add(spec):
        pairs = []
        clearance = {TABLE: TABLE_MARGIN}
        for name, shape, width, depth, height in obstacles:
            add_geom(spec.worldbody, name, shape, width, depth, height)
            geoms.append(name)
            clearance[name] = TABLE_MARGIN if height <= FLAT else OBJECT_MARGIN
            for body, names in arm.items():
                pairs += [(g, name, clearance[name]) for g in names]
                roles.update({frozenset((g, name)): (body, name) for g in names})
        if held is not None:
            name, shape, width, depth, height, *pose = held
            held_name = f"{name} (held)"
            # the held body's frame is the TCP's: the tcp site's pose in link6
            body = spec.body("link6").add_body(name=held_name, pos=[0, 0, TCP_OFFSET])
            xyzw = np.asarray(pose[3:])
            add_geom(body, held_name, shape, width, depth, height, pose[:3], [xyzw[3], *xyzw[:3]])
            for other in [o[0] for o in obstacles] + [TABLE]:
                pairs.append((held_name, other, clearance[other]))
                roles[frozenset((held_name, other))] = ("held", other)
            for link in (b for b in ARM if b not in GRIPPER):
                pairs += [(g, held_name, OBJECT_MARGIN) for g in arm[link]]
        return pairs

    geometry = checker.extended(add)
    m = geometry.model
    ordered = [roles.get(frozenset((m.geom(g1).name, m.geom(g2).name)))
               for g1, g2 in zip(m.pair_geom1, m.pair_geom2, strict=True)]
    return _Model(geometry, ordered, {name: m.geom(name).id for name in geoms})


def _place(model: _Model, scene: Scene, mj_model) -> None:
    """Put each obstacle's geom at its pose on this check's copy of the model."""
    for o in scene.obstacles:
        g = model.obstacle_geoms[o.name]
        mj_model.geom_pos[g] = o.position
        mj_model.geom_quat[g] = o.orientation[[3, 0, 1, 2]]   # MuJoCo's quaternions are wxyz
        mj_model.geom_sameframe[g] = 0   # compiled at the world's origin, it was taken to be the world's frame
