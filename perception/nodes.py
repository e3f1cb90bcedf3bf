"""Perception node types: `DetectObjects`, `LocateObject`, `ObjectVisible`, `FreeSpot`, `ObjectAt`, `ObjectIn`,
`LiquidLevel`, `NothingSpilt` (service "vision").

A lock-step vision service (the simulated wrist camera) renders when these nodes ask (`refresh`); a
threaded one (a real camera) is simply read. Poses written to the blackboard are plain lists,
`{position: [x, y, z], orientation: [qx, qy, qz, qw]}` in the base frame, so that they are recorded and
shown like any other entry.
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.core.context import declare_service
from bt_runtime.core.poses import side_grasp
from bt_runtime.core.registry import MAX_SECONDS, Param, register_node
from bt_runtime.nodes.base import Leaf, NodeFailure

from .glossary import GlossaryError
from .liquid import LevelReading, SpillReading, read_level, read_spill
from .placement import Disc, footprint_radius, free_spots, on_area
from .service import ObjectQueries, VisionError

declare_service("vision", "a camera: the simulated cell always has its wrist camera; for the real arm "
                          "configure one with BT_RUNTIME_CAMERA, or run `bt-runtime serve vision` with --robot remote",
                ObjectQueries)
DOWN = Rotation.from_quat([1.0, 0.0, 0.0, 0.0])  # TCP z pointing at the table
GRASPS = ("top", "side", "object", "position")
FRAME_LATENCY = 1.0   # s: the longest a look waits for its first frame beyond its `settle`
MAX_AGE = Param("max_age", "number", default=0.5, minimum=0, maximum=MAX_SECONDS, doc="how old (s) a sighting may be")
SETTLE = Param("settle", "number", default=0.3, minimum=0, maximum=MAX_SECONDS,
               doc="how long (s of runner time) to keep looking before giving up")
LEVEL = Param("level", "number", default=10.0, minimum=0, maximum=180,
              doc="a place target stands level on the table: a sighting whose tags show it tilted more (deg) is "
                  "not used (a small tag seen from afar fits a mirrored tilt too, which moves the target's "
                  "centre 9 cm up and turns it 14 deg) and the node looks again")


def vision_of(leaf: Leaf):
    """The vision service, refreshed (a lock-step one renders a frame if its latest is old; in a run in real
    time it detects the markers off the tick thread)."""
    vision = leaf.service("vision")
    refresh = getattr(vision, "refresh", None)
    if refresh is not None:
        refresh(background=leaf.context.clock.realtime)
    return vision


def _tcp_yaw(leaf: Leaf) -> float:
    robot = leaf.context.services.get("robot")
    if robot is None:
        return 0.0
    down_yaw = Rotation.from_quat(robot.state().orientation) * DOWN.inv()
    return float(down_yaw.as_euler("xyz")[2])


FINGER_REACH = 0.05   # m: the open fingers' outer faces from the TCP, along the tool's y axis
FINGER_ROOM = 0.015   # m: a top grasp whose open fingers come nearer another object takes the other pair of faces


def finger_room(position, yaw: float, others: list[Disc]) -> float:
    """How far (m) the open fingers of a top grasp at `position` turned `yaw` stay from the footprints of
    `others` (inf with none)."""
    across = Rotation.from_euler("z", yaw).apply([0.0, 1.0, 0.0])[:2] * FINGER_REACH
    return min((float(np.hypot(*(np.asarray(position[:2]) + side * across - (d.x, d.y)))) - d.radius
                for d in others for side in (1, -1)), default=np.inf)


def grasp_pose(obj, spec, kind: str, tcp_yaw: float = 0.0, on_table: bool = False,
               approach: float | None = None, others: list[Disc] = ()) -> dict:
    """The TCP pose that takes `obj` (a TrackedObject with glossary entry `spec`) the way `kind` says.

    top: from above, the fingers across a pair of faces; of the yaws the object's symmetry allows, the
    one nearest the current TCP yaw (the wrist turns least), unless its open fingers come within
    FINGER_ROOM of one of `others` (footprints of the objects around it): then the one whose fingers
    stay farthest from them (at level 2 the fingers opened along the line to a cube 8 cm away came 2.9 mm
    from its corner, seed 4016). side: horizontally, the tool's x axis up,
    along `approach` (yaw of the approach direction in the base frame, rad) or by default the tangent of
    the circle about the robot's base through the object (the tool then stands square to the forearm,
    far from the wrist singularity). object: the object's own pose (z up, its yaw).
    position: only the position (nodes then keep the tool's orientation). `on_table`: the object stands
    on the table (the base frame's z = 0), so the grasp height comes from the glossary (half its height
    plus the grasp offset) rather than from the tag, whose height on a round object is less certain.
    """
    position = [float(v) for v in obj.grasp_position]
    if on_table:
        position[2] = spec.height / 2 + spec.grasp_offset[2]
    if kind == "position":
        return {"position": position}
    if kind == "object":
        return {"position": position, "orientation": obj.quaternion.tolist()}
    if kind == "top":
        sym = np.radians(spec.yaw_symmetry)
        yaw = tcp_yaw if spec.yaw_symmetry >= 360 else obj.yaw + sym * np.round((tcp_yaw - obj.yaw) / sym)
        if spec.yaw_symmetry < 180 and finger_room(position, yaw, list(others)) < FINGER_ROOM:
            turns = [yaw + sym * k for k in (-1, 1)]   # the next faces round, the wrist turned either way
            yaw = min(turns, key=lambda y: (finger_room(position, y, list(others)) < FINGER_ROOM, abs(y - tcp_yaw)))
        rotation = Rotation.from_euler("z", yaw) * DOWN
    else:
        if approach is None:
            radial = np.array([obj.position[0], obj.position[1], 0.0])
            tangent = np.cross([0.0, 0.0, 1.0], radial / max(np.linalg.norm(radial), 1e-9))
        else:
            tangent = np.array([np.cos(approach), np.sin(approach), 0.0])
        rotation = side_grasp(tangent)
    return {"position": position, "orientation": rotation.as_quat().tolist()}


class _Settling(Leaf):
    """An action that gives vision `settle` seconds of runner time from when it starts."""

    expected_errors = (VisionError,)
    needs = ("vision",)

    def initialise(self) -> None:
        self._until = self.now() + float(self.p("settle"))


class _Looking(_Settling):
    """Keeps refreshing vision for up to `settle` seconds until `found()` is true."""

    def update(self) -> Status:
        vision = vision_of(self)
        if self.found(vision):
            return Status.SUCCESS
        if self.now() >= self._until:
            raise NodeFailure(self.give_up(vision))
        return Status.RUNNING

    def found(self, vision) -> bool:
        raise NotImplementedError

    def give_up(self, vision) -> str:
        raise NotImplementedError

    def level_target(self, vision, name: str, max_age: float):
        """The place target `name` as seen standing level (tilted at most `level` degrees), else None."""
        try:
            target = vision.locate(name, max_age)
        except VisionError:
            return None
        return target if target.tilt <= float(self.p("level")) else None

    def why_not_level(self, vision, name: str, max_age: float) -> str | None:
        """Why the place target `name` is seen but not level, or None (not seen, or level)."""
        try:
            target = vision.locate(name, max_age)
        except VisionError:
            return None
        if target.tilt <= float(self.p("level")):
            return None
        return (f"{name}'s tags show it tilted {target.tilt:.0f} deg (a place target stands level: at most "
                f"{float(self.p('level')):g} allowed), a pose not to be trusted")

    def why_not_located(self, vision, name: str) -> str:
        """Why `name` is not located: the vision service's reason, or that it is located after all."""
        try:
            vision.locate(name, float(self.p("max_age")))
        except VisionError as exc:
            return str(exc)
        return f"{name} not located"


@register_node("DetectObjects", kind="action", params=[
    Param("out", "array", required=True, direction="out", doc="entry for the list of object names seen"),
    Param("graspable", "boolean", default=False, doc="only objects the glossary gives a gripper closing"),
    Param("exclude", "array", default=[], doc="object names to leave out"),
    Param("kind", "string", doc="only objects of this glossary `kind` (cube, bottle, glass, ...)"),
    Param("colour", "string", doc="only objects of this glossary `colour` (red, green, blue, ...)"),
    MAX_AGE, SETTLE],
    doc="Looks for `settle` seconds, then writes the names of the objects seen (glossary order) to `out`: "
        "every object, or those the glossary describes as asked (`graspable`, `kind`, `colour`).")
class DetectObjects(_Settling):
    def update(self) -> Status:
        vision = vision_of(self)
        if self.now() < self._until:
            return Status.RUNNING
        exclude = set(self.p("exclude") or [])
        try:
            wanted = vision.glossary.matching(kind=self.p("kind"), colour=self.p("colour"))
        except GlossaryError as exc:
            raise NodeFailure(str(exc)) from None
        seen = {o.name for o in vision.objects(float(self.p("max_age"))) if not o.ambiguous}
        names = [spec.name for spec in wanted if spec.name in seen and spec.name not in exclude
                 and (spec.gripper_closing is not None or not self.p("graspable"))]
        self.write("out", names)
        self.feedback_message = f"seen: {', '.join(names) or 'nothing'}"
        return Status.SUCCESS


@register_node("LocateObject", kind="action", params=[
    Param("object", "string", required=True, doc="glossary name of the object"),
    Param("out", "pose", required=True, direction="out", doc="entry for the pose"),
    Param("grasp", "string", default="top", choices=GRASPS,
          doc="which pose: top or side (a TCP pose that grasps it), object (its own pose), position (only)"),
    Param("approach", "number", minimum=-360, maximum=360, doc="side grasps: yaw of the approach direction, degrees (default: tangential)"),
    Param("on_table", "boolean", default=False,
          doc="the object stands on the table: its height comes from the glossary, not from the tag"),
    MAX_AGE, SETTLE],
    doc="Writes the pose of `object` to `out`; fails if it is not seen within `settle` seconds.")
class LocateObject(_Looking):
    def found(self, vision) -> bool:
        name = self.p("object")
        if name not in vision.glossary:
            vision.glossary.get(name)  # raises naming the known objects
        try:
            obj = vision.locate(name, float(self.p("max_age")))
        except VisionError:
            return False
        approach = self.p("approach") if self.has("approach") else None
        pose = grasp_pose(obj, vision.glossary.get(name), self.p("grasp"), _tcp_yaw(self), bool(self.p("on_table")),
                          None if approach is None else np.radians(float(approach)), _around(vision, name))
        self.write("out", pose)
        self.feedback_message = f"{name} at {np.round(obj.position, 3).tolist()}"
        return True

    def give_up(self, vision) -> str:
        return self.why_not_located(vision, self.p("object"))


def _around(vision, name: str) -> list[Disc]:
    """The footprints of the objects located around `name` (place targets, flat or open, left out)."""
    glossary = vision.glossary
    return [Disc(float(o.position[0]), float(o.position[1]),
                 footprint_radius(glossary.get(o.name).width, glossary.get(o.name).yaw_symmetry))
            for o in vision.objects() if o.name != name and not o.ambiguous and glossary.get(o.name).place_area is None]


@register_node("ObjectVisible", kind="condition", params=[
    Param("object", "string", required=True, doc="glossary name of the object"), MAX_AGE],
    doc="Success while `object` is seen and its sighting is at most `max_age` old, else failure.")
class ObjectVisible(Leaf):
    expected_errors = (VisionError,)
    needs = ("vision",)

    def update(self) -> Status:
        vision = vision_of(self)
        return Status.SUCCESS if vision.visible(self.p("object"), float(self.p("max_age"))) else Status.FAILURE


def _position(value, what: str) -> np.ndarray:
    """The position of a pose value: {position: [x, y, z], ...}, [x, y, z, ...] or a list of 7."""
    position = value.get("position") if isinstance(value, dict) else value
    try:
        return np.asarray(position, float)[:3].reshape(3)
    except (TypeError, ValueError):
        raise NodeFailure(f"{what} must be a pose or a position [x, y, z], got {value!r}") from None


@register_node("FreeSpot", kind="action", params=[
    Param("target", "string", required=True, doc="glossary name of the place target (an entry with a place_area)"),
    Param("object", "string", required=True, doc="glossary name of the object to put down there"),
    Param("out", "pose", required=True, direction="out",
          doc="entry for the spot: a position on the target, at the target's own height (as LocateObject position)"),
    Param("occupant_age", "number", default=120.0, minimum=0, maximum=MAX_SECONDS,
          doc="how old (s) a sighting of what stands there may be: objects do not move by themselves, and from "
              "where the target is seen its walls can hide one that was put in and checked from above"),
    MAX_AGE, SETTLE, LEVEL],
    doc="Locates `target` (seen standing level) and what already stands on it, and writes a free spot for "
        "`object` to `out` (perception/placement.py packs from a corner); fails when the target is not seen "
        "level or nothing fits.")
class FreeSpot(_Looking):
    def found(self, vision) -> bool:
        glossary, target_name, name = vision.glossary, self.p("target"), self.p("object")
        spec, obj_spec = glossary.get(target_name), glossary.get(name)
        if spec.place_area is None:
            raise NodeFailure(f"{target_name} has no place_area in {glossary.source}: not a place target")
        target = self.level_target(vision, target_name, float(self.p("max_age")))
        if target is None:
            return False
        # other place targets (the tray beside the basket) are flat: their footprint blocks nothing here; an
        # ambiguous object (its tag seen at two places at once: a cube's side face half behind the basket's
        # wall) is where it was last seen unambiguously, not nowhere
        others = [o for o in vision.objects(float(self.p("occupant_age")))
                  if o.name not in (target_name, name) and glossary.get(o.name).place_area is None]
        occupied = [Disc(float(o.position[0]), float(o.position[1]),
                         footprint_radius(glossary.get(o.name).width, glossary.get(o.name).yaw_symmetry)) for o in others]
        origin = (float(target.position[0]), float(target.position[1]))
        spots = free_spots(spec.place_area, origin, target.yaw, occupied,
                           footprint_radius(obj_spec.width, obj_spec.yaw_symmetry))
        if not spots:
            there = [o.name for o, disc in zip(others, occupied, strict=True)
                     if on_area(spec.place_area, origin, target.yaw, disc)]
            raise NodeFailure(f"no room for {name} on the {target_name}: seen there {', '.join(there) or 'nothing'}")
        x, y = spots[0]
        self.write("out", {"position": [x, y, float(target.grasp_position[2])]})
        self.feedback_message = f"{name} goes to {[round(x, 3), round(y, 3)]} on the {target_name}"
        return True

    def give_up(self, vision) -> str:
        return (self.why_not_level(vision, self.p("target"), float(self.p("max_age")))
                or self.why_not_located(vision, self.p("target")))


@register_node("ObjectAt", kind="action", params=[
    Param("object", "string", required=True, doc="glossary name of the object"),
    Param("at", "pose", doc="where it should be: a pose or a position (only x, y are compared); "
                            "none: anywhere (only `upright` is checked)"),
    Param("offset", "array", default=[0.0, 0.0, 0.0], doc="added to `at` (base frame, m)"),
    Param("tolerance", "number", default=0.03, minimum=0, doc="horizontal distance allowed, m"),
    Param("height_tolerance", "number", minimum=0,
          doc="also compare the height with `at` (plus `offset`): the vertical distance allowed, m (default: "
              "not compared; e.g. a peg resting on a hole's chamfer is where it was put horizontally)"),
    Param("upright", "number", minimum=0, maximum=180,
          doc="also check it stands: its tags show it tilted at most this many degrees (default: not checked)"),
    MAX_AGE, SETTLE],
    doc="Checks with the camera that `object` is where it was put (and, with `upright`, that it stands): "
        "success once it is seen so; after `settle` s fails naming where and how it was seen, or why not seen.")
class ObjectAt(_Looking):
    def found(self, vision) -> bool:
        try:
            obj = vision.locate(self.p("object"), float(self.p("max_age")))
        except VisionError:
            return False
        given = self.given("at")
        self._off = float(np.linalg.norm(obj.position[:2] - self._wanted()[:2])) if given else 0.0
        self._rise = float(obj.position[2] - self._wanted()[2]) if given else 0.0
        self._seen = np.round(obj.position, 3).tolist()
        self._tilt = float(obj.tilt)
        where = f", {1000 * self._off:.0f} mm from where it was put" if given else ""
        if given and self.has("height_tolerance"):
            where += f", {1000 * self._rise:+.0f} mm in height"
        self.feedback_message = f"{self.p('object')} seen at {self._seen}{where}, tilted {self._tilt:.0f} deg"
        return self._off <= float(self.p("tolerance")) and not self._off_height() and not self._fallen()

    def _off_height(self) -> bool:
        return self.given("at") and self.has("height_tolerance") and abs(self._rise) > float(self.p("height_tolerance"))

    def _wanted(self) -> np.ndarray:
        return _position(self.p("at"), "ObjectAt's at") + _position(self.p("offset"), "ObjectAt's offset")

    def _fallen(self) -> bool:
        return self.has("upright") and self._tilt > float(self.p("upright"))

    def give_up(self, vision) -> str:
        name = self.p("object")
        try:
            vision.locate(name, float(self.p("max_age")))
        except VisionError as exc:
            return f"{name} not {'where it was put' if self.given('at') else 'seen standing'}: {exc}"
        if self._fallen():
            return (f"{name} fell over: its tags show it tilted {self._tilt:.0f} deg (at most "
                    f"{float(self.p('upright')):g} allowed), seen at {self._seen}")
        if self._off <= float(self.p("tolerance")) and self._off_height():
            return (f"{name} not at the height it was put: seen at {self._seen}, {1000 * self._rise:+.0f} mm "
                    f"from {np.round(self._wanted()[2], 3)} m (tolerance {1000 * float(self.p('height_tolerance')):.0f} mm)")
        return (f"{name} not where it was put: seen at {self._seen}, {1000 * self._off:.0f} mm "
                f"from {np.round(self._wanted(), 3).tolist()} (tolerance "
                f"{1000 * float(self.p('tolerance')):.0f} mm)")


@register_node("ObjectIn", kind="action", params=[
    Param("object", "string", required=True, doc="glossary name of the object"),
    Param("target", "string", required=True, doc="glossary name of the place target (an entry with a place_area)"),
    Param("target_age", "number", default=120.0, minimum=0, maximum=MAX_SECONDS,
          doc="how old (s) the target's sighting may be (a target is not moved: an earlier look will do)"),
    MAX_AGE, SETTLE, LEVEL],
    doc="Checks with the camera that `object` lies inside `target`'s place area (wherever on it): success once "
        "it is seen there; after `settle` s fails naming where it was seen, or why it or the target was not.")
class ObjectIn(_Looking):
    def found(self, vision) -> bool:
        spec = vision.glossary.get(self.p("target"))
        if spec.place_area is None:
            raise NodeFailure(f"{spec.name} has no place_area in {vision.glossary.source}: not a place target")
        try:
            obj = vision.locate(self.p("object"), float(self.p("max_age")))
        except VisionError:
            return False
        target = self.level_target(vision, spec.name, float(self.p("target_age")))
        if target is None:
            return False
        c, s = np.cos(target.yaw), np.sin(target.yaw)
        dx, dy = obj.position[:2] - target.position[:2]
        self._local = np.array([c * dx + s * dy, -s * dx + c * dy])   # in the target's frame
        self._seen = np.round(obj.position, 3).tolist()
        x0, x1, y0, y1 = spec.place_area
        self.feedback_message = f"{self.p('object')} seen at {self._seen}, {np.round(self._local, 3).tolist()} on the {spec.name}"
        return bool(x0 <= self._local[0] <= x1 and y0 <= self._local[1] <= y1)

    def give_up(self, vision) -> str:
        name, target = self.p("object"), self.p("target")
        try:
            vision.locate(name, float(self.p("max_age")))
            vision.locate(target, float(self.p("target_age")))
        except VisionError as exc:
            return f"{name} not seen in the {target}: {exc}"
        tilted = self.why_not_level(vision, target, float(self.p("target_age")))
        if tilted:
            return f"{name} not checked in the {target}: {tilted}"
        area = [round(v, 3) for v in vision.glossary.get(target).place_area]
        return (f"{name} not in the {target}: seen at {self._seen}, {np.round(self._local, 3).tolist()} in the "
                f"{target}'s frame, outside its place area {area}")


class _LiquidLook(_Looking):
    """Reads one depth frame taken over a container (`container`, standing `at`) by `read(frame, axis,
    spec)`, on the vision service (see measure()); `accept(reading)` decides."""

    def initialise(self) -> None:
        super().initialise()
        self._request = None   # the read of a frame, by the vision service (see measure())
        self._why = "no frame taken since the look began"
        self._reading = None
        self._since = float(self.p("since"))   # read now: `out` may name the same entry
        self._read = False   # a frame came back (read or not)

    def update(self) -> Status:
        # in a run in real time a frame comes back a render and a detection later (0.1-0.3 s under load): the
        # look lasts `settle` from the first, but at most FRAME_LATENCY more (a stepped run's comes at once)
        if not self._read and self._until <= self.now() < self._until + FRAME_LATENCY:
            return Status.SUCCESS if self.found(vision_of(self)) else Status.RUNNING
        return super().update()

    def found(self, vision) -> bool:
        if self._request is None:
            if getattr(vision, "measure", None) is None:
                raise NodeFailure("this vision service sends objects only (no depth images): the "
                                  f"{self.p('container')} cannot be looked into here")
            spec, axis = vision.glossary.get(self.p("container")), _position(self.p("at"), f"{self.args.spec.type}'s at")
            # only frames taken from now on: the arm stands over the container
            self._request = vision.measure(lambda frame: self.read(frame, axis, spec), after=vision.now())
        if not self._request.done():
            return False
        request, self._request = self._request, None
        self._read = True
        try:
            reading = request.result()
        except VisionError as exc:
            self._why = str(exc)   # a later frame may serve
            return False
        self._reading = reading
        return self.accept(reading)

    def terminate(self, new_status: Status) -> None:
        if getattr(self, "_request", None) is not None:
            self._request.cancel()
            self._request = None

    def read(self, frame, axis, spec):
        raise NotImplementedError

    def accept(self, reading) -> bool:
        raise NotImplementedError

    def poured(self, level: LevelReading) -> float:
        """What was poured since `since`, mL, rounded to the glossary's `step` where the liquid comes in
        portions (a reading is off by a fraction of one: at 16.98 drops for 17, the edge of the tolerance,
        it failed a pour the judge passed)."""
        step = self.service("vision").glossary.get(self.p("container")).liquid.step
        poured = level.quantity - self._since
        return float(step * round(poured / step)) if step else float(poured)

@register_node("LiquidLevel", kind="action", params=[
    Param("container", "string", default="glass", doc="glossary name of the container (an entry with `liquid`)"),
    Param("at", "pose", required=True, doc="where it stands: a pose or a position (only x, y are used)"),
    Param("quantity", "number", minimum=0,
          doc="mL that should have been poured into it since `since` (default or null: only read)"),
    Param("since", "number", default=0.0, minimum=0, doc="what it held before (the `out` of an earlier reading)"),
    Param("tolerance", "number", default=0.15, minimum=0, maximum=1, doc="fraction of `quantity` the pour may be off"),
    Param("short", "boolean", default=False,
          doc="succeed only when less than `quantity` was poured, by more than the tolerance, but at least half "
              "of it (the case for pouring more: under half, the pour missed the glass, or the liquid does not "
              "show, and more would go the same way)"),
    Param("out", "number", direction="out", doc="entry for what it holds now, mL"),
    SETTLE],
    doc="Reads what the container holds from the depth camera looking into it from above (perception/liquid.py), "
        "writes it to `out` and, given `quantity`, checks that `quantity` was poured since `since`; fails "
        "naming what it read, or why it could not.")
class LiquidLevel(_LiquidLook):
    def read(self, frame, axis, spec) -> LevelReading:
        return read_level(frame, axis, spec)

    def accept(self, reading: LevelReading) -> bool:
        held = round(reading.quantity, 1)
        if self.has("out"):
            self.write("out", held)
        self.feedback_message = f"the {self.p('container')} holds {held:g} mL ({1000 * reading.level:.0f} mm)"
        return not self.given("quantity") or self._poured_ok()

    def _poured_ok(self) -> bool:
        wanted, tolerance = float(self.p("quantity")), float(self.p("tolerance")) * float(self.p("quantity"))
        poured = self.poured(self._reading)
        if self.p("short"):
            return wanted / 2 <= poured < wanted - tolerance
        return abs(poured - wanted) <= tolerance

    def give_up(self, vision) -> str:
        name = self.p("container")
        if self._reading is None:
            return f"level in the {name} not read: {self._why}"
        poured = self.poured(self._reading)
        why = f"tolerance {100 * float(self.p('tolerance')):g} %"
        if self.p("short"):
            why = "under half of it: not poured again" if poured < float(self.p("quantity")) / 2 else "not short"
        return (f"{poured:.1f} mL poured into the {name} for {float(self.p('quantity')):g} wanted ({why}): it "
                f"holds {self._reading.quantity:.1f} mL ({1000 * self._reading.level:.0f} mm), it held {self._since:g} before")


@register_node("NothingSpilt", kind="action", params=[
    Param("container", "string", default="glass",
          doc="glossary name of the container (an entry with `liquid` and the liquid's `colour`)"),
    Param("at", "pose", required=True, doc="where it stands: a pose or a position (only x, y are used)"),
    Param("since", "number", default=0.0, minimum=0,
          doc="what it held before the pour (an earlier LiquidLevel's `out`): what was poured is named with the spill"),
    Param("allowed", "number", default=0.0, minimum=0, doc="mL that may lie spilt round it"),
    Param("reach", "number", default=0.25, minimum=0.05, maximum=1.0, doc="how far from its axis (m) the table is looked at"),
    Param("out", "number", direction="out", doc="entry for the mL seen spilt round it"),
    SETTLE],
    doc="Looks for liquid spilt on the table round the container, in the image the camera takes looking into it "
        "from above (perception/liquid.py: the liquid's colour lying on the table, its volume from the depth "
        "image, rounded to the glossary's `step`); writes it to `out` and fails when more than `allowed` is "
        "seen, naming the spilt and the poured volumes and where the spill lies. A liquid without a colour in "
        "the glossary (a clear one) is not looked for: the node fails saying so. The feedback says what share "
        "of the table within `reach` the camera saw.")
class NothingSpilt(_LiquidLook):
    def initialise(self) -> None:
        super().initialise()
        self._reach = float(self.p("reach"))   # read here: `read` runs on the vision service's thread

    def read(self, frame, axis, spec) -> tuple[LevelReading, SpillReading]:
        return read_level(frame, axis, spec), read_spill(frame, axis, spec, self._reach)

    def accept(self, reading) -> bool:
        level, spill = reading
        spilt = self._spilt(spill)
        if self.has("out"):
            self.write("out", spilt)
        self.feedback_message = (f"{spilt:g} mL spilt seen round the {self.p('container')} ({self._seen(spill)}); "
                                 f"{self.poured(level):.1f} mL poured into it")
        return spilt <= float(self.p("allowed"))

    def _spilt(self, spill: SpillReading) -> float:
        step = self.service("vision").glossary.get(self.p("container")).liquid.step
        return round(float(step * round(spill.quantity / step)) if step else spill.quantity, 1)

    @staticmethod
    def _seen(spill: SpillReading) -> str:
        return f"{100 * spill.seen:.0f} % of the table within {100 * spill.reach:g} cm of its axis seen"

    def give_up(self, vision) -> str:
        name = self.p("container")
        if self._reading is None:
            return f"spill round the {name} not looked for: {self._why}"
        level, spill = self._reading
        where = ", ".join(f"{ml:.0f} mL at ({x:.3f}, {y:.3f})" for x, y, ml in spill.patches)
        return (f"spilt: {self._spilt(spill):g} mL seen on the table round the {name} ({where}; "
                f"{float(self.p('allowed')):g} allowed, {self._seen(spill)}); {self.poured(level):.1f} mL poured into "
                f"it (it holds {level.quantity:.1f} mL, it held {self._since:g} before)")
