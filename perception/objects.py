"""Objects in the base frame: one frame's tag poses turned into object poses, then filtered over frames."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .glossary import Glossary, ObjectSpec
from .markers import Marker


@dataclass
class TrackedObject:
    """An object's filtered pose in the base frame (JSON-ready through `to_dict`).

    position: the reference point (bounding-box centre), m; yaw: about base z, rad, wrapped by the
    object's symmetry; timestamp: capture time of the latest frame that saw it; confidence 0..1: mean
    pose quality times the share of recent frames that saw it. ambiguous: its tag id was seen at places
    `candidates` too far apart to be one object in the latest frame that saw it; the pose is then not to
    be used (it is the last unambiguous one, if any).
    """

    name: str
    tag_id: int
    position: np.ndarray
    yaw: float
    timestamp: float
    confidence: float
    grasp_position: np.ndarray
    observations: int = 1
    ambiguous: bool = False
    candidates: list[np.ndarray] = field(default_factory=list)
    camera: str = ""
    tilt: float = 0.0   # degrees between the object's up axis (as its tags show it) and the base's z

    @property
    def quaternion(self) -> np.ndarray:
        return Rotation.from_euler("z", self.yaw).as_quat()

    @property
    def T_base_obj(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", self.yaw).as_matrix()
        T[:3, 3] = self.position
        return T

    def age(self, now: float) -> float:
        return now - self.timestamp

    def to_dict(self) -> dict:
        return {"name": self.name, "tag_id": self.tag_id, "position": self.position.tolist(),
                "quaternion": self.quaternion.tolist(), "yaw": self.yaw,
                "grasp_position": self.grasp_position.tolist(), "timestamp": self.timestamp,
                "confidence": self.confidence, "observations": self.observations, "ambiguous": self.ambiguous,
                "candidates": [c.tolist() for c in self.candidates], "camera": self.camera, "tilt": self.tilt}


@dataclass
class Observation:
    """One object seen in one frame."""

    position: np.ndarray
    yaw: float
    quality: float
    timestamp: float
    tilt: float = 0.0


def wrap_yaw(yaw: float, symmetry_deg: float) -> float:
    """Yaw folded into [-sym/2, sym/2) for an object that looks the same every `symmetry_deg` degrees."""
    sym = math.radians(symmetry_deg)
    return (yaw + sym / 2) % sym - sym / 2


def observe(spec: ObjectSpec, T_base_tag: np.ndarray, marker: Marker, timestamp: float) -> Observation:
    """The object's reference point and yaw from one tag pose.

    The reference point is `tag_offset` carried through the tag frame. Objects stand upright, so the
    yaw is that of the tag's x axis projected on the table (its y axis when x is near vertical, as for a
    tag turned on its face), folded by the object's symmetry: any face of a cube gives the same answer.
    The tilt (degrees) is how far the object's up axis is from the base's z: `tag_up` in the tag frame, or
    without it (a cube: any face down is standing) the tag axis nearest the vertical.
    """
    R = T_base_tag[:3, :3]
    position = R @ np.asarray(spec.tag_offset) + T_base_tag[:3, 3]
    axis = R[:, 0] if abs(R[2, 0]) < 0.7 else R[:, 1]
    yaw = wrap_yaw(math.atan2(axis[1], axis[0]), spec.yaw_symmetry)
    quality = 1.0 / (1.0 + max(marker.reprojection_error, 0.0))  # 1 for a perfect fit, 0.5 at 1 px RMS
    up_z = R[2] @ np.asarray(spec.tag_up) if spec.tag_up is not None else np.abs(R[2]).max()
    tilt = math.degrees(math.acos(float(np.clip(up_z, -1.0, 1.0))))
    return Observation(position, yaw, quality, timestamp, tilt)


def mean_yaw(yaws: list[float], symmetry_deg: float) -> float:
    """Circular mean of yaws that repeat every `symmetry_deg` (angles scaled to a full turn first)."""
    k = 360.0 / symmetry_deg
    z = np.mean(np.exp(1j * k * np.asarray(yaws)))
    return wrap_yaw(float(np.angle(z)) / k, symmetry_deg)


class ObjectTracker:
    """Filters object poses over the last `window` seconds of frames; flags tag ids seen at two places.

    A new position further than `jump` from the filtered one starts the history afresh (the object was
    moved); the filtered pose is the median position and circular-mean yaw of the window.
    """

    def __init__(self, glossary: Glossary, window: float = 0.5, jump: float = 0.02):
        self.glossary, self.window, self.jump = glossary, window, jump
        self._history: dict[str, deque[Observation]] = {}
        self._frames: deque[float] = deque()
        self.objects: dict[str, TrackedObject] = {}

    @staticmethod
    def same_place_distance(spec: ObjectSpec) -> float:
        """Two tags of one id whose reference points are closer than this are one object (faces of a cube)."""
        return max(0.02, 0.5 * spec.width)

    def update(self, seen: list[tuple[Marker, np.ndarray]], timestamp: float, camera: str = "") -> None:
        """One frame: (marker, T_base_tag) pairs, captured at `timestamp`; ids not in the glossary are skipped."""
        self._frames.append(timestamp)
        while self._frames and self._frames[0] < timestamp - self.window:
            self._frames.popleft()
        by_object: dict[str, list[Observation]] = {}
        for marker, T_base_tag in seen:
            spec = self.glossary.by_id(marker.id)
            if spec is None:
                continue
            by_object.setdefault(spec.name, []).append(observe(spec, T_base_tag, marker, timestamp))
        for name, observations in by_object.items():
            self._update_object(self.glossary.get(name), observations, timestamp, camera)

    def _update_object(self, spec: ObjectSpec, observations: list[Observation], timestamp: float, camera: str):
        history = self._history.setdefault(spec.name, deque())
        positions = np.array([o.position for o in observations])
        spread = np.linalg.norm(positions[:, None] - positions[None], axis=2).max()
        previous = self.objects.get(spec.name)
        if spread > self.same_place_distance(spec):
            history.clear()  # not averaged: which one is the object is not vision's to guess
            if previous is None:
                previous = TrackedObject(spec.name, spec.tag_id, positions[0], 0.0, timestamp, 0.0, positions[0])
                self.objects[spec.name] = previous
            previous.ambiguous, previous.candidates, previous.confidence = True, list(positions), 0.0
            previous.timestamp, previous.camera = timestamp, camera
            return
        best = max(observations, key=lambda o: o.quality)
        if history and np.linalg.norm(best.position - previous.position) > self.jump:
            history.clear()
        history.append(best)
        while history[0].timestamp < timestamp - self.window:
            history.popleft()
        position = np.median([o.position for o in history], axis=0)
        yaw = mean_yaw([o.yaw for o in history], spec.yaw_symmetry)
        seen_share = min(1.0, len(history) / len(self._frames))
        confidence = float(np.mean([o.quality for o in history]) * seen_share)
        grasp = position + Rotation.from_euler("z", yaw).apply(spec.grasp_offset)
        self.objects[spec.name] = TrackedObject(spec.name, spec.tag_id, position, yaw, timestamp, confidence, grasp,
                                                observations=len(history), camera=camera,
                                                tilt=float(np.median([o.tilt for o in history])))
