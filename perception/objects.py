"""Objects in the base frame: one tag pose turned into an object pose (tracks.py filters them over frames)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .glossary import ObjectSpec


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
    """One object seen in one frame, through one tag and one of its pose solutions.

    rotation: the object frame in the base frame as the tag shows it: z its up axis, x its yaw axis made
    square to it (unlike `yaw`, it keeps the tilt; tracks.orientation_distance compares two).
    """

    position: np.ndarray
    yaw: float
    quality: float
    timestamp: float
    tilt: float
    rotation: Rotation
    reprojection_error: float


def wrap_yaw(yaw: float, symmetry_deg: float) -> float:
    """Yaw folded into [-sym/2, sym/2) for an object that looks the same every `symmetry_deg` degrees."""
    sym = math.radians(symmetry_deg)
    return (yaw + sym / 2) % sym - sym / 2


def observe(spec: ObjectSpec, T_base_tag: np.ndarray, reprojection_error: float, timestamp: float) -> Observation:
    """The object's reference point and yaw from one tag pose (of RMS `reprojection_error` pixels).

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
    error = max(float(reprojection_error), 0.0)
    quality = 1.0 / (1.0 + error)  # 1 for a perfect fit, 0.5 at 1 px RMS
    if spec.tag_up is not None:
        up = R @ np.asarray(spec.tag_up)
    else:
        nearest = int(np.argmax(np.abs(R[2])))
        up = R[:, nearest] * np.sign(R[2, nearest])
    tilt = math.degrees(math.acos(float(np.clip(up[2], -1.0, 1.0))))
    x = axis - (axis @ up) * up
    if np.linalg.norm(x) < 1e-6:   # the yaw axis along the up axis (a bottle fallen on its tag's x): any other
        x = np.cross(up, R[:, 2]) if abs(up @ R[:, 2]) < 0.9 else np.cross(up, R[:, 1])
    x /= np.linalg.norm(x)
    rotation = Rotation.from_matrix(np.column_stack([x, np.cross(up, x), up]), assume_valid=True)  # orthonormal
    return Observation(position, yaw, quality, timestamp, tilt, rotation, error)


def mean_yaw(yaws: list[float], symmetry_deg: float) -> float:
    """Circular mean of yaws that repeat every `symmetry_deg` (angles scaled to a full turn first)."""
    k = 360.0 / symmetry_deg
    z = np.mean(np.exp(1j * k * np.asarray(yaws)))
    return wrap_yaw(float(np.angle(z)) / k, symmetry_deg)
