"""Object tracks: which sightings of an object to believe, frame after frame, and its filtered pose.

A planar tag's pose has two solutions (IPPE): the tag as it is and the tag mirrored about the viewing ray,
tilted by a few tens of degrees. A small, distant or head-on tag with half a pixel of corner noise fits the
mirror better in a good share of frames (bench/tracks.py), and through the tag offset the mirror moves and
tilts the object. So each object keeps a track, and a frame's sighting is used only when it agrees with it:

- Gate: a sighting agrees with a pose when its orientation is within `gate_angle` (20 deg; scipy rotations,
  up to the yaw symmetry; a round object by its up axis alone) and its reference point within `gate_position`
  (3 cm) plus what that angle moves it by, `tag_offset` from the tag (`position_gate`) of it. The
  level-2 hand-eye error alone (5 mm, 1.5 deg: 13 mm at 0.5 m) may put a still object up to twice that
  apart from two views, and a head-on 30 mm tag at 0.6-0.8 m under 0.5 px of corner noise tilted even the
  better of its two solutions by up to 21-25 deg in 40 renders.
- Prediction: the object rests where the track has it (the filtered pose); once it is known to move with
  the camera (an object in the gripper, seen by the wrist camera), first where it would be had it moved with
  the camera since its last accepted sighting.
- Choice: of a tag's plausible solutions (`Marker.plausible`: as good a fit as the best, and not refuted by
  depth), those that agree with the first prediction any agrees with, and of these the one that stands most
  upright (objects stand on the table, config/glossary.yaml). Taking the one nearest the track instead let
  the noise of head-on views drag the basket's track 20 deg off in the bench (8 sightings over 20 deg off
  in 206, against 2); an object leaning 20 deg still reads 16.7-21.6 deg (5-95 %) there. A sighting that
  agrees with no prediction is compared with the one rejected just before (at rest, or moved with the
  camera since), else its most upright solution is taken; so is a new object's first sighting, which
  starts its track.
- Moves: a sighting that agrees with no prediction is rejected; `confirm` (3) consecutive such sightings
  that agree with each other move the track there: at rest (a person moved the object), or moving with the
  camera if they agreed only in the camera's frame (the arm carries it), after which each sighting that moves
  with the camera is taken at once, until one agrees with the object resting where it was last seen (put
  down). 3 so that one outlier, or a mirror seen twice from a camera held still, moves nothing, while at 10
  frames a second (the simulated camera) the third sighting comes 0.2 s after the first; in the bench's
  noisy sequences of a still cell (3 x 300 frames) rejected sightings came one at a time and nothing moved.

A place target's (the tray, the basket: a glossary `place_area`) tag is turned, about its centre, into the
plane the depth image shows over its face (`Marker.depth_normal`) where depth shows one: the target's centre
lies 8 to 12 cm from its tag, so a tilt of its tag moves it by centimetres, and a face's tilt from its corners
is what an occluder over one corner corrupts (level 2, seed 4013: a bottle's cap over a corner of the
basket's tag, the basket seen tilted 12 deg and 2 cm low from the table view, FreeSpot refused it).

The filtered pose is the median position, the mean orientation (its tilt is the published tilt) and the
circular-mean yaw of the accepted sightings of the last `window` seconds, restarted when the track moves or
the object moves with the camera. Every decision is logged (logger perception.tracks: rejections, moves and
choices against the lower reprojection error at INFO, the rest at DEBUG) with the solution used, why, the
reprojection errors and the solutions left aside; `decisions` holds the latest per object.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field, replace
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
class _Seen:
    """A sighting with the camera that made it and the camera's pose then."""

    observation: Observation
    T_base_cam: np.ndarray
    camera: str

    def carried_to(self, T_base_cam: np.ndarray, camera: str) -> tuple[np.ndarray, Rotation] | None:
        """Where the object seen then is now if it moved with the camera since (None for another camera)."""
        if camera != self.camera:
            return None
        moved = T_base_cam @ invert(self.T_base_cam)
        o = self.observation
        return moved[:3, :3] @ o.position + moved[:3, 3], Rotation.from_matrix(moved[:3, :3]) * o.rotation


@dataclass
class _Track:
    history: deque[Observation]     # accepted sightings of the window
    position: np.ndarray            # the filtered pose: where the object rests
    rotation: Rotation
    last: _Seen                     # the latest accepted sighting
    carried: bool = False           # it moves with the camera (in the gripper under a wrist camera)
    candidate: list[_Seen] = field(default_factory=list)   # consecutive sightings away from the track
    agreed: set[str] = field(default_factory=set)          # how they agreed: "base", "camera" (frame)


@cache
def _turns(symmetry_deg: float) -> Rotation:
    """The turns about the up axis under which an object of `symmetry_deg` looks the same."""
    return Rotation.from_euler("z", np.arange(round(360.0 / symmetry_deg))[:, None] * symmetry_deg, degrees=True)


def _rotation_distance(a: Rotation, b: Rotation, symmetry_deg: float) -> np.ndarray:
    """Degrees between each rotation of `a` and each of `b`, shaped (len(a), len(b)) (a single rotation counts
    as one), the least over the turns about the object's up axis under which it looks the same.

    By quaternions (two rotations an angle t apart have |q1 . q2| = cos(t/2)): one scipy product per call
    rather than one per pair and turn, which at ~30 us each would cost milliseconds a frame."""
    turns = _turns(symmetry_deg)
    k = len(turns)
    if b.single:
        qb = (b * turns).as_quat()[None]
    else:
        m = len(b)
        qb = (b[np.repeat(np.arange(m), k)] * turns[np.tile(np.arange(k), m)]).as_quat().reshape(m, k, 4)
    dots = np.abs(np.einsum("ni,mki->nmk", a.as_quat().reshape(-1, 4), qb)).max(axis=2)
    return np.degrees(2.0 * np.arccos(np.clip(dots, 0.0, 1.0)))


def orientation_distance(a: Rotation, b: Rotation, spec: ObjectSpec) -> np.ndarray:
    """Degrees between orientations of the object `spec` (as `_rotation_distance`), up to its yaw symmetry; a round one (yaw_symmetry 360, whose
    yaw nothing uses: its tags, one on each side, show yaws a quarter turn apart) by its up axis alone."""
    if spec.yaw_symmetry < 360:
        return _rotation_distance(a, b, spec.yaw_symmetry)
    ups = a.apply([0.0, 0.0, 1.0]).reshape(-1, 3) @ b.apply([0.0, 0.0, 1.0]).reshape(-1, 3).T
    return np.degrees(np.arccos(np.clip(ups, -1.0, 1.0)))


def _aligned(rotation: Rotation, reference: Rotation, symmetry_deg: float) -> Rotation:
    """`rotation` turned about its up axis by the symmetry turn that brings it nearest `reference`."""
    options = rotation * _turns(symmetry_deg)
    return options[int(np.argmax(np.abs(options.as_quat() @ reference.as_quat())))]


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
            errors = [s.reprojection_error for s in marker.solutions]
            options = [Sighting(marker.id, _index(marker, s), errors,
                                observe(spec, self._face(spec, marker, T_base_cam @ s.T_cam_tag, T_base_cam),
                                        s.reprojection_error, timestamp))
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

    @staticmethod
    def _face(spec: ObjectSpec, marker: Marker, T_base_tag: np.ndarray, T_base_cam: np.ndarray) -> np.ndarray:
        """A place target's tag pose turned (about the tag's centre) so that its face lies in the plane the
        depth image shows there (`Marker.depth_normal`), if it shows one: its tilt then moves the target's
        centre, 12 cm away, by 2.5 cm (see the module docstring)."""
        if spec.place_area is None or marker.depth_normal is None:
            return T_base_tag
        normal = T_base_cam[:3, :3] @ marker.depth_normal
        turn, _ = Rotation.align_vectors(normal[None], T_base_tag[:3, 2][None])
        out = T_base_tag.copy()
        out[:3, :3] = turn.as_matrix() @ T_base_tag[:3, :3]
        return out

    # --- one object, one frame --------------------------------------------------------------------------
    def position_gate(self, spec: ObjectSpec) -> float:
        """`gate_position` plus what an orientation within `gate_angle` moves the reference point by, `tag_offset`
        away from the tag (the basket's, 13 cm from its tag, by 4 cm)."""
        return self.gate_position + float(np.linalg.norm(spec.tag_offset)) * np.sin(np.radians(self.gate_angle))

    def _distances(self, spec: ObjectSpec, observations: list[Observation], position: np.ndarray,
                   rotation: Rotation) -> np.ndarray:
        """How far each sighting is from a pose, in gates: at most 1 where the two agree."""
        rotations = Rotation.concatenate([o.rotation for o in observations])
        offsets = np.linalg.norm([o.position - position for o in observations], axis=1)
        return np.maximum(offsets / self.position_gate(spec),
                          orientation_distance(rotations, rotation, spec)[:, 0] / self.gate_angle)

    def _choose(self, spec: ObjectSpec, options: list[Sighting], poses: list[_Pose]) -> tuple[Sighting, _Pose]:
        """A tag's solution: of those that agree with the first of `poses` any agrees with, the most upright
        (not the nearest: that one drags the track along with the noise of a head-on tag), else the most
        upright of all."""
        for pose in poses:
            d = self._distances(spec, [s.observation for s in options], pose.position, pose.rotation)
            if d.min() <= 1:
                return min((s for s, di in zip(options, d, strict=True) if di <= 1),
                           key=lambda s: s.observation.tilt), pose
        upright = min(options, key=lambda s: (s.observation.tilt, s.observation.reprojection_error))
        return upright, _Pose("upright", "stands most upright", upright.observation.position,
                              upright.observation.rotation)

    def _update_object(self, spec: ObjectSpec, tags: list[list[Sighting]], T_base_cam: np.ndarray,
                       timestamp: float, camera: str) -> Decision:
        track = self._tracks.get(spec.name)
        poses = []   # what a sighting is compared with, in order
        if track is not None:
            carried = track.last.carried_to(T_base_cam, camera) if track.carried else None
            if carried is not None:
                poses.append(_Pose("carried", "moves with the camera, as it did", *carried))
            poses.append(_Pose("rests", "rests where the track has it", track.position, track.rotation))
            if track.candidate:
                before = track.candidate[-1]
                poses.append(_Pose("before", "where it was seen just before", before.observation.position,
                                   before.observation.rotation))
                moved = before.carried_to(T_base_cam, camera)
                if moved is not None:
                    poses.append(_Pose("before", "moved with the camera since seen just before", *moved))
        choices = [(*self._choose(spec, options, poses), options) for options in tags]
        agreeing = [c for c in choices if c[1].kind in ("carried", "rests")]
        # one object if every tag has a solution near the best one's (a tag that agrees with nothing may
        # have chosen its mirror)
        reference = max(agreeing or choices, key=lambda c: c[0].observation.quality)[0].observation.position
        near = [min((s.observation for s in options), key=lambda o: np.linalg.norm(o.position - reference)).position
                for _, _, options in choices]
        if max(np.linalg.norm(p - reference) for p in near) > self.same_place_distance(spec):
            positions = np.array([s.observation.position for s, _, _ in choices])
            return self._ambiguous(spec, positions, timestamp, camera, [s for s, _, _ in choices])
        sighting, pose, _ = max(agreeing or choices, key=lambda c: c[0].observation.quality)
        left = [s for _, _, options in choices for s in options if s is not sighting]
        o, seen = sighting.observation, _Seen(sighting.observation, T_base_cam, camera)
        if agreeing:
            off = (f"{1000 * np.linalg.norm(o.position - pose.position):.0f} mm, "
                   f"{orientation_distance(o.rotation, pose.rotation, spec).item():.0f} deg off")
            track.carried = pose.kind == "carried"
            self._accept(spec, track, [seen], track.carried, timestamp)
            return Decision(spec.name, timestamp, "carried" if track.carried else "accepted", f"{pose.text} ({off})",
                            sighting, left)
        if track is None:
            track = self._tracks[spec.name] = _Track(deque(), o.position, o.rotation, seen)
            self._accept(spec, track, [seen], True, timestamp)
            return Decision(spec.name, timestamp, "new", f"first sighting, the solution that {pose.text}",
                            sighting, left)
        return self._away(spec, track, sighting, pose, left, timestamp, seen)

    def _away(self, spec: ObjectSpec, track: _Track, sighting: Sighting, pose: _Pose, left: list[Sighting],
              timestamp: float, seen: _Seen) -> Decision:
        """A sighting that agrees with no prediction: rejected, unless it is the `confirm`th in a row to agree
        with the one before (at rest, or moving with the camera): the track then moves there."""
        o = sighting.observation
        off = (f"{1000 * np.linalg.norm(o.position - track.position):.0f} mm, "
               f"{orientation_distance(o.rotation, track.rotation, spec).item():.0f} deg from the track")
        agreed = set()
        if pose.kind == "before":   # in which frames it agrees with the sighting before: at rest, with the camera
            before = track.candidate[-1]
            moved = before.carried_to(seen.T_base_cam, seen.camera)
            if self._distances(spec, [o], before.observation.position, before.observation.rotation)[0] > 1:
                agreed.add("camera")
            if moved is None or self._distances(spec, [o], *moved)[0] > 1:
                agreed.add("base")
        if pose.kind != "before" or (track.agreed | agreed) >= {"base", "camera"}:
            track.candidate, track.agreed, agreed = [], set(), set()   # a new run starts here
        track.candidate.append(seen)
        track.agreed |= agreed
        if len(track.candidate) < self.confirm:
            return Decision(spec.name, timestamp, "rejected", f"{off} (no solution agrees with it); "
                            f"{len(track.candidate)} of {self.confirm} sightings there to move it", sighting, left)
        n, track.carried = len(track.candidate), "camera" in track.agreed
        self._accept(spec, track, track.candidate[-1:] if track.carried else track.candidate, True, timestamp)
        how = "moving with the camera" if track.carried else "there"
        return Decision(spec.name, timestamp, "moved", f"{n} consecutive sightings agree {how}, {off}", sighting, left)

    def _accept(self, spec: ObjectSpec, track: _Track, seen: list[_Seen], restart: bool, timestamp: float) -> None:
        """Take `seen` into the filter (afresh with `restart`) and publish the filtered pose."""
        history = track.history
        if restart:
            history.clear()
        for s in seen:   # kept turned by the symmetry to agree with the history, so that they average
            reference = history[-1].rotation if history else s.observation.rotation
            history.append(replace(s.observation, rotation=_aligned(s.observation.rotation, reference,
                                                                       spec.yaw_symmetry)))
        while history[0].timestamp < timestamp - self.window:
            history.popleft()
        track.candidate, track.agreed, track.last = [], set(), seen[-1]
        track.position = np.median([o.position for o in history], axis=0)
        track.rotation = Rotation.concatenate([o.rotation for o in history]).mean()
        # the tilt of the mean orientation, not the median tilt: noise tilts a head-on tag every way, and the
        # median of how much is biased up
        tilt = float(np.degrees(np.arccos(np.clip(track.rotation.as_matrix()[2, 2], -1.0, 1.0))))
        yaw = mean_yaw([o.yaw for o in history], spec.yaw_symmetry)
        seen_share = min(1.0, len(history) / len(self._frames))
        confidence = float(np.mean([o.quality for o in history]) * seen_share)
        grasp = track.position + Rotation.from_euler("z", yaw).apply(spec.grasp_offset)
        self.objects[spec.name] = TrackedObject(spec.name, spec.tag_id, track.position, yaw, timestamp, confidence,
                                                grasp, observations=len(history), camera=seen[-1].camera, tilt=tilt)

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
    return next(i for i, s in enumerate(marker.solutions, 1) if s is solution)
