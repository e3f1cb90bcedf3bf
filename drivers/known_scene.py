"""The cell as the robot knows it (`KnownScene`), the `Scene` each motion is checked against
(`drivers.scene_check`): what the vision service located, with the glossary's sizes, and what the robot did
to it since.

- Each located object is an obstacle where vision last saw it: a cylinder for a round object (glossary
  `yaw_symmetry` 360), else a box, `width` across and `height` tall, upright at its yaw; a place target (a
  glossary `place_area`: the tray, the basket) a box over its place area mirrored about its centre and
  `WALL` wider on every side (the basket's 200 x 150 mm exactly; its `width` is its longer side only); a tall
  one (a bottle, the glass) whose tags show it tilted over 45 degrees (lying) a box `height` square and
  `width` tall, whichever way it lies.
- An upright object whose box, as seen, ends within `ON_TABLE` of the table top stands on it: its box is
  set on the table (a tag's height is the least certain part of its pose, and a bottle's tag, below its
  middle, put its top 10 mm low). A round object with a glossary `top` (a bottle's neck and cap) is two
  cylinders: its body, `width` across, and on it its top (obstacle "<name> top"), which is what the fingers
  pass when they leave a bottle put down (12 mm from its neck, 2.9 mm from a 60 mm cylinder to its top).
- A gripper closing (`gripper_commanded`) with the commanded TCP inside an object's box (grown by
  `GRASP_TOLERANCE`) takes it: from then on it is the held object, fixed where it was in the TCP frame, and
  no obstacle, while the fingers stay held up short of the closing (by more than `BLOCKED`, as
  `IsHolding` judges): once they close on nothing (a miss, the person took it) nothing is held, and
  where the object is, is not known (the camera saw it in the gripper) until vision sees it again.
- Opening the gripper on it lets it go: it stands where the gripper left it until vision sees it again,
  if something is there to stand on (its lowest point within `SUPPORT` of the table or of the top of an
  object under it); let go in the air (to the person's hand) where it is is not known.

Vision is read through its public queries (`objects()`, `glossary`, `now()`); nothing here looks at a
simulator's ground truth: in the simulation, too, the robot knows what its camera saw.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from . import gripper as gripper_units
from .scene_check import Obstacle, Scene

GRASP_TOLERANCE = 0.01   # m: the TCP this far outside an object's box still closes on it
BLOCKED = 30             # vendor units: fingers this far short of the closing are held up by something (IsHolding)
LYING = 45.0             # degrees of tilt beyond which an object lies
WALL = 0.005             # m: a place target's walls (or rim) beyond its place area
SUPPORT = 0.03           # m: an object let go this near what is under it stands on it
ON_TABLE = 0.02          # m: an upright object seen with its bottom this near the table top stands on it

_KNOWN: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # robot -> KnownScene
_LOCK = threading.Lock()


class KnownScene:
    """What `robot` knows of the cell from `vision` (a vision service) and its own gripper commands."""

    def __init__(self, robot, vision):
        self.robot, self.vision = robot, vision
        self._held: Obstacle | None = None            # pose in the TCP frame
        self._closing = 0.0                           # the closing command it was taken with
        # name -> (where it was let go, None where not known, and when): vision's sightings until then are older
        self._released: dict[str, tuple[Obstacle | None, float]] = {}

    def obstacles(self) -> list[Obstacle]:
        """The located objects, each where it was last seen or let go, the held one left out; a bottle as
        its body and its top."""
        return [shape for o in self._located() for shape in self._shapes(o)]

    def _located(self) -> list[Obstacle]:
        held = self.held()
        out = []
        for obj in self.vision.objects():
            if held is not None and obj.name == held.name:
                continue
            released = self._released.get(obj.name)
            if released is None or obj.timestamp > released[1]:
                out.append(self._obstacle(obj))
            elif released[0] is not None:
                out.append(released[0])
        return out

    def held(self) -> Obstacle | None:
        """The object in the gripper (its pose in the TCP frame), or None."""
        if self._held is not None and float(self.robot.state().gripper) <= self._closing + BLOCKED:
            self._released[self._held.name] = (None, float(self.vision.now()))   # gone from the gripper
            self._held = None
        return self._held

    def snapshot(self) -> Scene:
        """The scene to check a motion handed over now against."""
        opening = float(np.clip(self.robot.state().gripper, gripper_units.CLOSED, gripper_units.OPEN))  # reads 850.000002
        return Scene(tuple(self.obstacles()), self.held(), opening)

    def gripper_commanded(self, position: float) -> None:
        """A gripper command was sent: closing with the TCP in an object takes it, opening lets go."""
        p, R = self._tcp()
        if position >= float(self.robot.state().gripper):   # opening
            held, self._held = self.held(), None
            if held is not None:
                put = replace(held, position=p + R.apply(held.position),
                              orientation=(R * Rotation.from_quat(held.orientation)).as_quat())
                self._released[held.name] = (put if self._supported(put) else None, float(self.vision.now()))
            return
        inside = [o for o in self._located() if o.inside(p[None], GRASP_TOLERANCE)[0]]
        if not inside:
            return
        o = min(inside, key=lambda o: float(np.linalg.norm(o.position - p)))
        self._released.pop(o.name, None)
        self._closing = position
        self._held = replace(o, position=R.inv().apply(o.position - p),
                             orientation=(R.inv() * Rotation.from_quat(o.orientation)).as_quat())

    def _supported(self, put: Obstacle) -> bool:
        """Whether `put` (base frame) is let go near enough the table or an object under it to stand there."""
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * np.array(put.size) / 2
        lowest = float((Rotation.from_quat(put.orientation).apply(corners) + put.position)[:, 2].min())
        tops = [0.0] + [o.position[2] + o.height / 2 for o in self.obstacles()
                        if o.name != put.name and o.inside(put.position[None], 0.0, footprint=True)[0]]
        return lowest - max(tops) <= SUPPORT

    def _tcp(self) -> tuple[np.ndarray, Rotation]:
        robot = self.robot
        p, q = robot.commanded_pose() if hasattr(robot, "commanded_pose") else \
            (robot.state().position, robot.state().orientation)
        return np.asarray(p, float), Rotation.from_quat(q)

    def _obstacle(self, obj) -> Obstacle:
        spec = self.vision.glossary.get(obj.name)
        yaw = Rotation.from_euler("z", obj.yaw).as_quat()
        position = np.asarray(obj.position, float)
        if getattr(obj, "tilt", 0.0) > LYING and spec.height > spec.width:
            side = max(spec.height, spec.width)
            return Obstacle(obj.name, "box", side, spec.width, position, yaw)
        if abs(position[2] - spec.height / 2) <= ON_TABLE:   # standing on the table
            position = np.array([position[0], position[1], spec.height / 2])
        if spec.place_area is not None:
            x0, x1, y0, y1 = spec.place_area
            return Obstacle(obj.name, "box", 2 * (max(-x0, x1) + WALL), spec.height, position,
                            yaw, 2 * (max(-y0, y1) + WALL))
        shape = "cylinder" if spec.yaw_symmetry >= 360 else "box"
        return Obstacle(obj.name, shape, spec.width, spec.height, position, yaw)

    def _shapes(self, o: Obstacle) -> list[Obstacle]:
        """`o`, or for an upright round object with a glossary `top`, its body and its top."""
        spec = self.vision.glossary.get(o.name)
        if spec.top is None or o.shape != "cylinder":
            return [o]   # lying (a box)
        up = Rotation.from_quat(o.orientation).apply([0.0, 0.0, 1.0])
        width, height = spec.top
        body = replace(o, height=o.height - height, position=o.position - up * height / 2)
        top = replace(o, name=f"{o.name} top", width=width, height=height,
                      position=o.position + up * (o.height - height) / 2)
        return [body, top]


def of(context) -> KnownScene | None:
    """The KnownScene of the context's robot from its vision service (made on first use; None without
    either)."""
    robot, vision = context.services.get("robot"), context.services.get("vision")
    if robot is None or vision is None:
        return None
    with _LOCK:
        known = _KNOWN.get(robot)
        if known is None or known.vision is not vision:
            known = _KNOWN[robot] = KnownScene(robot, vision)
        return known


def gripper_commanded(robot, position: float) -> None:
    """Tell `robot`'s KnownScene, if it has one, of a gripper command (`KnownScene.gripper_commanded`)."""
    known = _KNOWN.get(robot)
    if known is not None and gripper_units.in_range(position):
        known.gripper_commanded(float(position))
