"""Object tracks: which sightings of an object to believe, frame after frame, and its filtered pose.

A planar tag's pose has two solutions (IPPE): the tag as it is and the tag mirrored about the viewing ray,
tilted by a few tens of degrees. A small, distant or head-on tag with half a pixel of corner noise fits the
mirror better in a good share of frames (bench/tracks.py), and through the tag offset the mirror moves and
tilts the object. So each object keeps a track, and a frame's sighting is used only when it agrees with it:

- Prediction: where the track says the object is now. Either it rests where it was (the filtered pose), or
  it moved with the camera since its last accepted sighting (an object in the gripper seen by the wrist
  camera); the second is a prediction of its own only once the camera has moved.
- Choice: of a tag's plausible solutions (`Marker.plausible`: as good a fit as the best), the one that
  agrees best with a prediction; for a sighting that agrees with none, the one nearest the place it was seen
  at just before (a move in progress), else the one that stands most upright (objects stand on the table,
  config/glossary.yaml): that is also how a new object's first sighting is chosen.
- Gate: a sighting agrees with a pose when its reference point is within `gate_position` (m) and its
  orientation within `gate_angle` (degrees, scipy rotation distance, up to the yaw symmetry) of it.
- Moves: a sighting that agrees with no prediction is rejected; `confirm` consecutive such sightings that
  agree with each other move the track there (the object was put elsewhere while the camera looked away or
  stood still). 3 by default: in the bench's noisy static sequences the longest run of mutually consistent
  rejected sightings was 1, and at 10 frames a second (the simulated camera) 3 sightings follow a move in 0.2 s.

The filtered pose is the median position, circular-mean yaw and median tilt of the accepted sightings of the
last `window` seconds (restarted when the track moves or the object rides with the camera). Every choice is
logged (logger perception.tracks: rejections and moves at INFO, the rest at DEBUG) and `decisions` holds the
latest per object.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from scipy.spatial.transform import Rotation

from .frames import invert
from .glossary import Glossary, ObjectSpec
from .markers import Marker, PoseSolution
from .objects import Observation, TrackedObject, mean_yaw, observe

log = logging.getLogger(__name__)


@dataclass
class Sighting:
    """One solution of one tag as an object pose: `solution` is 1 for the tag's best reprojection error, 2 for
    the other; `errors` are the RMS pixels of all the tag's solutions."""

    tag_id: int
    solution: int
    errors: list[float]
    observation: Observation

    def describe(self) -> str:
        o = self.observation
        return (f"solution {self.solution} ({o.reprojection_error:.2f} px) at {np.round(o.position, 3).tolist()} "
                f"tilted {o.tilt:.0f} deg")


@dataclass
class Decision:
    """What one frame's sightings of an object came to: verdict accepted (agrees with the track), carried (moved
    with the camera), new (first sighting), moved (the track moved there), rejected or ambiguous; `why` in
    words, the sighting used (or the one rejected) and the other solutions left aside."""

    name: str
    timestamp: float
    verdict: str
    why: str
    sighting: Sighting | None = None
    left: list[Sighting] = field(default_factory=list)

    def __str__(self) -> str:
        s = self.sighting
        used = f"tag {s.tag_id} {s.describe()}" if s is not None else ""
        others = "; ".join(f"tag {o.tag_id} {o.describe()}" for o in self.left)
        errors = f", errors {', '.join(f'{e:.2f}' for e in s.errors)} px" if s is not None else ""
        return (f"{self.name} at t={self.timestamp:.3f}: {self.verdict} {used}{errors}: {self.why}"
                + (f" (not used: {others})" if others else ""))


@dataclass
class _Pose:
    """A pose a sighting is compared with: `kind` rests (the track's filtered pose), carried (moved with the
    camera), before (the sighting away from the track just before) or upright (none: the most upright
    solution); `text` says it in words."""

    kind: str
    text: str
    position: np.ndarray
    rotation: Rotation


@dataclass
class _Track:
    history: deque[Observation]                 # accepted sightings of the window
    position: np.ndarray                        # the filtered pose, the "rests" prediction
    rotation: Rotation
    last: Observation                           # the latest accepted sighting and the camera that made it
    camera: str
    T_base_cam: np.ndarray
    candidate: list[Observation] = field(default_factory=list)   # consecutive sightings away from the track


@cache
def _turns(symmetry_deg: float) -> Rotation:
    """The turns about the up axis under which an object of `symmetry_deg` looks the same."""
    return Rotation.from_euler("z", np.arange(round(360.0 / symmetry_deg))[:, None] * symmetry_deg, degrees=True)


def rotation_distance(a: Rotation, b: Rotation, symmetry_deg: float = 360.0) -> float:
    """Degrees between two object orientations, the least over the turns about the object's up axis under
    which it looks the same."""
    return float(np.degrees(((a.inv() * b) * _turns(symmetry_deg)).magnitude().min()))


def _aligned(rotation: Rotation, reference: Rotation, symmetry_deg: float) -> Rotation:
    """`rotation` turned about its up axis by the symmetry turn that brings it nearest `reference`."""
    options = rotation * _turns(symmetry_deg)
    return options[int(np.argmin((reference.inv() * options).magnitude()))]


class ObjectTracker:
    """Tracks objects over frames (see the module docstring); flags tag ids seen at two places at once.

    `objects` maps names to their TrackedObject, `decisions` to the latest Decision.
    """

    def __init__(self, glossary: Glossary, window: float = 0.5, gate_position: float = 0.03,
                 gate_angle: float = 20.0, confirm: int = 3):
        if gate_position <= 0 or gate_angle <= 0 or confirm < 1:
            raise ValueError(f"object tracker: gate_position > 0, gate_angle > 0 and confirm >= 1, got "
                             f"{gate_position}, {gate_angle}, {confirm}")
        self.glossary, self.window = glossary, window
        self.gate_position, self.gate_angle, self.confirm = gate_position, gate_angle, confirm
        self._tracks: dict[str, _Track] = {}
        self._frames: deque[float] = deque()
        self.objects: dict[str, TrackedObject] = {}
        self.decisions: dict[str, Decision] = {}

    @staticmethod
    def same_place_distance(spec: ObjectSpec) -> float:
        """Two tags of one id whose reference points are closer than this are one object (faces of a cube)."""
        return max(0.02, 0.5 * spec.width)

    def update(self, seen: list[tuple[Marker, list[PoseSolution]]], T_base_cam: np.ndarray, timestamp: float,
               camera: str = "") -> None:
        """One frame: each marker with the pose solutions still in question (in the camera frame), the camera
        pose, its capture time and name; ids not in the glossary are skipped."""
        self._frames.append(timestamp)
        while self._frames and self._frames[0] < timestamp - self.window:
            self._frames.popleft()
        by_object: dict[str, list[list[Sighting]]] = {}
        for marker, solutions in seen:
            spec = self.glossary.by_id(marker.id)
            if spec is None or not solutions:
                continue
            errors = [s.reprojection_error for s in marker.solutions] or [s.reprojection_error for s in solutions]
            options = [Sighting(marker.id, _index(marker, s), errors,
                                observe(spec, T_base_cam @ s.T_cam_tag, s.reprojection_error, timestamp))
                       for s in solutions]
            by_object.setdefault(spec.name, []).append(options)
        for name, tags in by_object.items():
            decision = self._update_object(self.glossary.get(name), tags, T_base_cam, timestamp, camera)
            self.decisions[name] = decision
            overruled = decision.sighting is not None and decision.sighting.solution != 1
            if decision.verdict in ("rejected", "moved", "ambiguous") or overruled:
                log.info("%s", decision)
            else:
                log.debug("%s", decision)

    # --- one object, one frame --------------------------------------------------------------------------
    def _distance(self, spec: ObjectSpec, position: np.ndarray, rotation: Rotation, pose: _Pose) -> float:
        """How far a pose is from `pose`, in gates: at most 1 when the two agree."""
        return max(float(np.linalg.norm(position - pose.position)) / self.gate_position,
                   rotation_distance(rotation, pose.rotation, spec.yaw_symmetry) / self.gate_angle)

    def _predictions(self, spec: ObjectSpec, track: _Track, T_base_cam: np.ndarray, camera: str) -> list[_Pose]:
        rests = _Pose("rests", "rests where the track has it", track.position, track.rotation)
        if camera != track.camera:
            return [rests]
        moved = T_base_cam @ invert(track.T_base_cam)   # the camera's motion since the last accepted sighting
        carried = _Pose("carried", "moved with the camera", moved[:3, :3] @ track.last.position + moved[:3, 3],
                        Rotation.from_matrix(moved[:3, :3]) * track.last.rotation)
        if self._distance(spec, carried.position, carried.rotation, rests) <= 1:
            return [rests]   # the camera has not moved enough to tell the two apart
        return [rests, carried]

    def _nearest(self, spec: ObjectSpec, options: list[Sighting], poses: list[_Pose]):
        """(sighting, pose) of the option nearest one of `poses` if they agree, else None."""
        scored = [(self._distance(spec, s.observation.position, s.observation.rotation, p), i, s, p)
                  for i, s in enumerate(options) for p in poses]
        best = min(scored, key=lambda x: x[:2], default=None)
        return (best[2], best[3]) if best is not None and best[0] <= 1 else None

    def _choose(self, spec: ObjectSpec, options: list[Sighting], predictions: list[_Pose],
                before: list[_Pose]) -> tuple[Sighting, _Pose]:
        """A tag's solution: the one agreeing with a prediction, else with the sighting before, else the most
        upright."""
        chosen = self._nearest(spec, options, predictions) or self._nearest(spec, options, before)
        if chosen is None:
            upright = min(options, key=lambda s: (s.observation.tilt, s.observation.reprojection_error))
            chosen = upright, _Pose("upright", "stands most upright", upright.observation.position,
                                    upright.observation.rotation)
        return chosen

    def _update_object(self, spec: ObjectSpec, tags: list[list[Sighting]], T_base_cam: np.ndarray,
                       timestamp: float, camera: str) -> Decision:
        track = self._tracks.get(spec.name)
        predictions = self._predictions(spec, track, T_base_cam, camera) if track else []
        before = ([_Pose("before", "where it was seen just before", track.candidate[-1].position,
                         track.candidate[-1].rotation)] if track and track.candidate else [])
        choices = [(*self._choose(spec, options, predictions, before), options) for options in tags]
        positions = np.array([s.observation.position for s, _, _ in choices])
        spread = np.linalg.norm(positions[:, None] - positions[None], axis=2).max()
        if spread > self.same_place_distance(spec):
            return self._ambiguous(spec, positions, timestamp, camera, [s for s, _, _ in choices])
        agreeing = [c for c in choices if c[1].kind in ("rests", "carried")]
        sighting, pose, options = max(agreeing or choices, key=lambda c: c[0].observation.quality)
        left = [s for _, _, o in choices for s in o if s is not sighting]
        o = sighting.observation
        off = (f"{1000 * np.linalg.norm(o.position - pose.position):.0f} mm, "
               f"{rotation_distance(o.rotation, pose.rotation, spec.yaw_symmetry):.0f} deg off")
        if agreeing:
            carried = pose.kind == "carried"
            self._accept(spec, track, [o], carried, T_base_cam, timestamp, camera)
            return Decision(spec.name, timestamp, "carried" if carried else "accepted", f"{pose.text} ({off})",
                            sighting, left)
        if track is None:
            track = self._tracks[spec.name] = _Track(deque(), o.position, o.rotation, o, camera, T_base_cam)
            self._accept(spec, track, [o], True, T_base_cam, timestamp, camera)
            return Decision(spec.name, timestamp, "new", f"first sighting, the solution that {pose.text}",
                            sighting, left)
        if pose.kind != "before":
            track.candidate = []
        track.candidate.append(o)
        off = (f"{1000 * np.linalg.norm(o.position - track.position):.0f} mm, "
               f"{rotation_distance(o.rotation, track.rotation, spec.yaw_symmetry):.0f} deg from the track")
        if len(track.candidate) >= self.confirm:
            n = len(track.candidate)
            self._accept(spec, track, track.candidate, True, T_base_cam, timestamp, camera)
            return Decision(spec.name, timestamp, "moved", f"{n} consecutive sightings agree there, {off}",
                            sighting, left)
        return Decision(spec.name, timestamp, "rejected", f"{off} (no solution agrees with it); "
                        f"{len(track.candidate)} of {self.confirm} sightings there to move it", sighting, left)

    def _accept(self, spec: ObjectSpec, track: _Track, observations: list[Observation], restart: bool,
                T_base_cam: np.ndarray, timestamp: float, camera: str) -> None:
        """Take `observations` into the filter (afresh with `restart`) and publish the filtered pose."""
        history = track.history
        if restart:
            history.clear()
        history.extend(observations)
        while history[0].timestamp < timestamp - self.window:
            history.popleft()
        track.candidate = []
        track.last, track.camera, track.T_base_cam = observations[-1], camera, T_base_cam
        track.position = np.median([o.position for o in history], axis=0)
        reference = history[-1].rotation
        track.rotation = Rotation.concatenate([_aligned(o.rotation, reference, spec.yaw_symmetry)
                                               for o in history]).mean()
        yaw = mean_yaw([o.yaw for o in history], spec.yaw_symmetry)
        seen_share = min(1.0, len(history) / len(self._frames))
        confidence = float(np.mean([o.quality for o in history]) * seen_share)
        grasp = track.position + Rotation.from_euler("z", yaw).apply(spec.grasp_offset)
        self.objects[spec.name] = TrackedObject(spec.name, spec.tag_id, track.position, yaw, timestamp, confidence,
                                                grasp, observations=len(history), camera=camera,
                                                tilt=float(np.median([o.tilt for o in history])))

    def _ambiguous(self, spec: ObjectSpec, positions: np.ndarray, timestamp: float, camera: str,
                   chosen: list[Sighting]) -> Decision:
        """One id at places too far apart to be one object: flagged, not averaged (which one is the object is
        not vision's to guess); the track is left as it was."""
        previous = self.objects.get(spec.name)
        if previous is None:
            previous = TrackedObject(spec.name, spec.tag_id, positions[0], 0.0, timestamp, 0.0, positions[0])
            self.objects[spec.name] = previous
        previous.ambiguous, previous.candidates, previous.confidence = True, list(positions), 0.0
        previous.timestamp, previous.camera = timestamp, camera
        return Decision(spec.name, timestamp, "ambiguous", f"tag {spec.tag_id} seen at {len(positions)} places",
                        None, chosen)


def _index(marker: Marker, solution: PoseSolution) -> int:
    """1-based place of `solution` among the marker's solutions (by reprojection error)."""
    for i, s in enumerate(marker.solutions, 1):
        if s is solution:
            return i
    return 1
