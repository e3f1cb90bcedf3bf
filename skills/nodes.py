"""The `Skill` node: runs a learned skill (PICK, PLACE, POUR, SHAKE, ...) on the arm.

What it does when it starts:

1. gets the model of `skill` by `method` from the "skills" service (found, or trained once and cached);
2. generates a motion from where the arm is (or from `start`, moving there first) to the goal;
3. shapes it (below) and hands it to the robot with its nominal timing (`drivers.execution.Fit`, the
   node's `speed` and `acc`): the driver slows it down uniformly if needed (`time_path`);
4. executes it through the robot, split at the gripper event: the arm stops there, the gripper
   closes (to the glossary's closing for `object`, else fully) or opens, then the motion goes on.

Goal and anchor. A demonstrated PICK ends lifted above the cube and a PLACE ends above the target;
what a tree knows is where the cube is (perception). With `anchor: event` (the default) `goal` names
the pose of the gripper event (where the gripper closes or opens), and the motion's end is that pose
plus the event-to-end displacement of the model's own default motion. The generated motion is then
bent so that its event sample is exactly at `goal`: the error is blended in along a minimum-jerk weight
from 0 at the start to 1 at the event (a via-point, as in via-point conditioned primitives); learned
motions retargeted to a new goal miss a grasp point by a few millimetres (DMP) to centimetres (GMM),
which the gripper cannot forgive. A skill without a gripper event (POUR, SHAKE) is anchored at its end.

Start. By default the motion starts where the arm is, or at `start` (the arm moves there first). With
`relative_start` it starts where the demonstrations started relative to their end: the end's position
less the demos' mean start-to-end span, the tool's orientation kept. Every learner then generates the
motion it was shown, moved to the goal, instead of stretching it over a span it was not shown. For the
POUR this is what sets where the bottle tips over the glass: started from a fixed place, the spans
followed the glass, and BC, which adds its learned deviation to the straight line from start to end,
tipped the spout off the spot where the drops land (docs/tasks.md, "Results", has the figures).
`start_min` bounds the start's coordinates from below (base frame): the motion starts at its first pose
within the bounds, gathering pace from rest there, the way to it left out. For a glass near the robot
the relative start took the wrist over the spot where the first bottle was put aside and knocked it
over; POUR keeps x at 0.28 or more. (Raising the start to the bound instead squeezed the whole motion
towards the glass, and the jet missed it.)

Objects in the way. Each part is checked by the driver against the cell as the robot knows it (the
objects vision located, the held one: `drivers.scene_check`); a part that would touch a located object is
bent over it through via points (`avoiding_step`, docs/drivers.md) before the node fails naming it.

Pouring. `max_tilt` (degrees) caps the rotation away from the starting orientation: the motion is
followed (eased to rest) until it reaches that tilt, holds there `hold` seconds, and goes back the way
it came to where the tipping began, then on to the end. A bottle whose flow stops at a tilt that grows
as it empties pours a quantity set by the tilt; `hold` lets a slow flow finish.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from bt_runtime.core.registry import Param, register_node
from bt_runtime.nodes.base import NodeFailure
from bt_runtime.util.errors import UserError
from drivers.motion import (
    EXECUTION_RANGES,
    GRIPPER_OPEN,
    POSE_OFFSET,
    TO_START,
    Fit,
    MotionLeaf,
    SceneCollision,
    Step,
    TcpTrajectory,
    closing_for,
    gripper_step,
    move_step,
    pose_parts,
    trajectory_step,
)

from . import METHOD_NAMES
from .trajectory import min_jerk

DT = 0.01
SPEED_RANGE, ACC_RANGE = EXECUTION_RANGES["speed"], EXECUTION_RANGES["acc"]
EVENT_MIN_CHANGE = 100   # vendor units: a smaller change of the gripper profile is no gripper event
TILT_REST = np.radians(3.0)
RAMP = 25    # samples over which a motion started part way (start_min) gathers pace from rest
VIA_CLEARANCE = 0.03   # m: a via point lifts the part of the arm that would touch an object this far over its top
VIA_POINTS = 3         # at most this many via points a motion is bent through

log = logging.getLogger("skills.nodes")


def gripper_event(gripper: np.ndarray) -> tuple[int, bool] | None:
    """(index, closes) of the first sample past the middle of the gripper profile's change, or None."""
    lo, hi = float(np.min(gripper)), float(np.max(gripper))
    if hi - lo < EVENT_MIN_CHANGE:
        return None
    mid = 0.5 * (lo + hi)
    past = np.flatnonzero((gripper - mid) * (gripper[0] - mid) < 0)
    return (int(past[0]), bool(gripper[-1] < gripper[0])) if len(past) else None


@lru_cache(maxsize=64)
def event_to_end(model) -> tuple[np.ndarray, Rotation] | None:
    """Displacement from the gripper event to the end of the model's default motion: (base-frame
    translation, rotation in the event frame), or None for a skill without a gripper event."""
    traj = model.generate(dt=DT)
    event = gripper_event(traj.gripper)
    if event is None:
        return None
    k = event[0]
    rotations = Rotation.from_quat(traj.orientation)
    return traj.position[-1] - traj.position[k], rotations[k].inv() * rotations[-1]


def through(t: np.ndarray, position: np.ndarray, rotations: Rotation, k: int, target_p: np.ndarray,
            target_r: Rotation) -> tuple[np.ndarray, Rotation]:
    """The motion bent so that sample `k` is at the target: the error blended in by a minimum-jerk weight
    rising from 0 at the start to 1 at sample k, and kept after it."""
    w = min_jerk(t / t[k]) if t[k] > 0 else np.ones_like(t)
    error_p = target_p - position[k]
    error_r = (target_r * rotations[k].inv()).as_rotvec()
    return position + w[:, None] * error_p, Rotation.from_rotvec(w[:, None] * error_r) * rotations


def _resample(position: np.ndarray, rotations: Rotation, s: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """Poses at fractional sample indices `s` (linear in position, slerp in orientation)."""
    idx = np.arange(len(position))
    s = np.clip(s, 0, len(position) - 1)
    p = np.column_stack([np.interp(s, idx, position[:, i]) for i in range(3)])
    return p, Slerp(idx, rotations)(s)


def _slowing(u: np.ndarray) -> np.ndarray:
    """From 0 at rate 2 to 1 at rest, u from 0 to 1, with no acceleration at either end (the quintic
    Hermite profile 2u - 2u^3 + u^4; its rate 2 (1 - u)^2 (1 + 2u) never turns negative)."""
    return 2 * u - 2 * u ** 3 + u ** 4


def _ease_out(i: float, j: float) -> np.ndarray:
    """Fractional indices from i, at the motion's own pace (one index a sample), slowing to rest at j."""
    u = np.linspace(0.0, 1.0, max(2, int(round(2 * (j - i)))) + 1)
    return i + (j - i) * _slowing(u)


def _ease_in(i: float, j: float) -> np.ndarray:
    """Fractional indices from rest at i, gathering pace to one index a sample at j."""
    u = np.linspace(0.0, 1.0, max(2, int(round(2 * (j - i)))) + 1)
    return j - (j - i) * _slowing(1.0 - u)


def _crossing(tilt: np.ndarray, cap: float, i: int, side: int) -> float:
    """The fractional index next to sample i (at or over `cap`) where the tilt crosses `cap`, towards
    sample i + side (under it)."""
    j = i + side
    if not 0 <= j < len(tilt) or tilt[j] >= tilt[i]:
        return float(i)
    return i + side * (tilt[i] - cap) / (tilt[i] - tilt[j])


def limit_tilt(position: np.ndarray, rotations: Rotation, max_tilt: float | None, hold: float,
               dt: float = DT) -> tuple[np.ndarray, Rotation]:
    """The motion with its rotation from the start capped at `max_tilt` (rad) and a `hold` s pause at its
    most tilted point (see the module docstring).

    The tipping (from the last sample at rest orientation before the peak, a, to the first sample that
    reaches the cap, c) slows from the motion's own pace at a to rest at c; during the hold the pose blends
    (minimum jerk) from c to the sample where the way back leaves the cap, c2 (same tilt; a retargeted
    primitive drifts a little in between); from there the way back gathers pace from rest to the motion's
    own at the end of the tipping, b, and the motion goes on as generated. The pace matches where the
    generated motion is joined (at a and b the arm is still moving: the tilt is under TILT_REST, not
    nought): eased to rest there instead, the speed jumped at the joins, and fitting that into the
    acceleration limits slowed the whole pour several times over (docs/tasks.md, "Results")."""
    tilt = (rotations * rotations[0].inv()).magnitude()
    peak = int(np.argmax(tilt))
    cap = tilt[peak] if max_tilt is None else min(max_tilt, tilt[peak])
    if hold <= 0 and cap >= tilt[peak]:
        return position, rotations
    before = np.flatnonzero(tilt[:peak] < TILT_REST)
    after = np.flatnonzero(tilt[peak:] < TILT_REST)
    a = int(before[-1]) if len(before) else 0
    b = peak + int(after[0]) if len(after) else len(tilt) - 1
    c = _crossing(tilt, cap, a + int(np.flatnonzero(tilt[a:peak + 1] >= cap - 1e-9)[0]), -1)
    c2 = _crossing(tilt, cap, peak + int(np.flatnonzero(tilt[peak:b + 1] >= cap - 1e-9)[-1]), +1)
    tip = _resample(position, rotations, _ease_out(a, c))
    back = _resample(position, rotations, _ease_in(c2, b))
    w = min_jerk(np.linspace(0.0, 1.0, max(2, int(round(hold / dt)))))
    ends_p, ends_r = _resample(position, rotations, np.array([c, c2]))
    blend_r = Slerp([0.0, 1.0], ends_r)(w)
    blend_p = ends_p[0] + w[:, None] * (ends_p[1] - ends_p[0])
    head = np.arange(a)
    tail = np.arange(b + 1, len(tilt))
    return (np.concatenate([position[head], tip[0], blend_p, back[0], position[tail]]),
            Rotation.concatenate([rotations[head], tip[1], blend_r, back[1], rotations[tail]]))


def within_bounds(position: np.ndarray, rotations: Rotation, bound: np.ndarray,
                  event: int | None = None) -> tuple[np.ndarray, Rotation, int | None]:
    """The motion from its first sample with every coordinate at `bound` or more, gathering pace there
    from rest (over RAMP samples of it), and where sample `event` is in it. What is left out is the way
    from a start that the bound forbids; the rest stays where it was generated. Raising the start to the
    bound instead squeezed the motion towards its end: a pour over a glass near the robot tipped the
    bottle 3.3 cm too far on, and the jet missed the glass (level 2, seed 3007)."""
    inside = np.flatnonzero(np.all(position >= bound, axis=1))
    if not len(inside):
        raise NodeFailure(f"the motion never comes within start_min {np.round(bound, 3).tolist()}")
    k = int(inside[0])
    if k == 0:
        return position, rotations, event
    if event is not None and event < k:
        raise NodeFailure(f"start_min {np.round(bound, 3).tolist()} leaves out the motion's gripper event")
    j = min(k + RAMP, len(position) - 1)
    s = np.concatenate([_ease_in(k, j), np.arange(j + 1, len(position))])
    position, rotations = _resample(position, rotations, s)
    return position, rotations, None if event is None else int(np.searchsorted(s, event))


def lifted(path: TcpTrajectory, vias: list[tuple[float, float]]) -> TcpTrajectory:
    """`path` bent up through via points (share of its duration, height m): each lifts the TCP by a
    minimum-jerk weight rising from 0 at the start to 1 at its share and back to 0 at the end (its ends
    stay: the start, the grasp or the release), the lifts of several the highest of them."""
    s = (path.t - path.t[0]) / max(path.duration, 1e-9)
    lift = np.zeros(len(s))
    for share, height in vias:
        w = np.where(s <= share, min_jerk(np.clip(s / share, 0, 1)), min_jerk(np.clip((1 - s) / (1 - share), 0, 1)))
        lift = np.maximum(lift, height * w)
    return TcpTrajectory(path.t, path.position + lift[:, None] * [0.0, 0.0, 1.0], path.orientation, path.gripper,
                         fit=path.fit)


def avoiding_step(label: str, robot, path: TcpTrajectory, scene) -> Step:
    """`trajectory_step` of a learned motion that, refused for touching a located object (SceneCollision),
    is bent over it through via points (`lifted`: the part that would touch it passed VIA_CLEARANCE over its
    top there, the driver timing the bent path afresh), up to VIA_POINTS of them, before it fails with the
    first refusal. What it touches at its very start or end (the grasp), or that has no top (the table),
    cannot be passed over: it fails so."""
    accepted = [path]

    def prepare():
        vias: list[tuple[float, float]] = []
        candidate, first = path, None
        while True:
            try:
                start = trajectory_step(label, robot, candidate, scene).prepare()
                accepted[0] = candidate
                return start
            except SceneCollision as exc:
                first = first or exc
                if exc.top is None or not 0.0 < exc.share < 1.0 or len(vias) == VIA_POINTS:
                    raise first from None
                now = float(np.interp(exc.share, *_lift_at(path, candidate)))
                vias.append((exc.share, now + exc.top + VIA_CLEARANCE - float(exc.point[2])))
                candidate = lifted(path, vias)
                log.info("%s: %s; bent over %s through %d via point(s)", label, exc, exc.obstacle, len(vias))
    return Step(label, prepare, lambda progress: trajectory_step(label, robot, accepted[0], scene).resume(progress))


def _lift_at(path: TcpTrajectory, bent: TcpTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """(shares, heights): how far `bent` (the same samples, bent up) is above `path` along its duration."""
    s = (bent.t - bent.t[0]) / max(bent.duration, 1e-9)
    base = np.interp(s, (path.t - path.t[0]) / max(path.duration, 1e-9), path.position[:, 2])
    return s, bent.position[:, 2] - base


def _bounds(value) -> np.ndarray:
    """`start_min` as (3,) floats, -inf where null; a bad value fails the node naming it."""
    try:
        if isinstance(value, (list, tuple)) and len(value) == 3:
            return np.array([-np.inf if v is None else float(v) for v in value])
    except (TypeError, ValueError):
        pass
    raise NodeFailure(f"start_min: expected [x, y, z] (numbers or null), got {value!r}")


@register_node("Skill", kind="action", params=[
    Param("skill", "string", required=True, doc="skill name: its model is models/<skill>_<method>.npz"),
    Param("method", "string", default="dmp", choices=METHOD_NAMES, doc="learning method"),
    Param("goal", "pose", doc="pose of the gripper event (anchor event) or of the end; without an orientation "
                              "the tool keeps its own; default: the demonstrations' mean goal"),
    POSE_OFFSET,
    Param("start", "pose", doc="where the motion starts (the arm moves there first); default: where it is"),
    Param("relative_start", "boolean", default=False,
          doc="start where the demonstrations started relative to their end (the arm moves there first, the "
              "tool's orientation kept): the learned motion moved to the goal, not stretched; not with `start`"),
    Param("start_min", "array", doc="[x, y, z] m, base frame (null: no bound): the motion starts at its first "
                                    "pose with every coordinate at these values or more (clear of what stands "
                                    "nearer), the way there left out"),
    Param("anchor", "string", default="event", choices=("event", "end"),
          doc="what `goal` names: the gripper event (falls back to the end without one) or the end"),
    Param("duration_scale", "number", default=1.0, minimum=0.05, maximum=20,
          doc="duration relative to the demonstrations' (a motion lasts at most 60 s)"),
    Param("cycles", "number", minimum=0.5, maximum=50, doc="rhythmic skills: number of cycles (sets the duration)"),
    Param("object", "string", doc="what the gripper takes at a closing event (its glossary closing)"),
    Param("max_tilt", "number", minimum=0, maximum=180, doc="cap on the rotation from the start, degrees (pouring)"),
    Param("hold", "number", default=0.0, minimum=0, maximum=60, doc="pause at the most tilted point, s"),
    Param("speed", "number", minimum=SPEED_RANGE[0], maximum=SPEED_RANGE[1],
          doc="TCP speed limit of this motion, m/s, within the thesis' SPEED range (its Table 4.6; default: "
              "the robot's limit): a faster learned motion is slowed down as a whole"),
    Param("acc", "number", minimum=ACC_RANGE[0], maximum=ACC_RANGE[1],
          doc="TCP acceleration limit of this motion, m/s^2, within the thesis' ACC range (default: the robot's "
              "limit); slowing a rhythmic skill lowers its frequency")],
    doc="Runs a learned skill from the arm's pose to `goal`; running while moving, progress as feedback.")
class Skill(MotionLeaf):
    needs = ("robot", "skills")
    expected_errors = (*MotionLeaf.expected_errors, UserError)

    def setup(self, **kwargs) -> None:
        """Load (or train) the model before the first tick when skill and method are known by then; when
        they are not (written by another node later), or the model cannot be had, the tick says why."""
        try:
            self.service("skills").model(self.p("skill"), self.p("method"))
        except Exception as exc:  # noqa: BLE001 - reported by the tick that needs the model
            log.debug("%s: model not prepared before the run: %s", self.name, exc)

    def plan(self):
        request, library, method = self._request(), self.service("skills"), self.p("method")
        cycles = float(self.p("cycles")) if self.has("cycles") else None
        scale = float(self.p("duration_scale"))

        def steps():
            # the model is looked up with the steps, in real time off the tick: reading its file and hashing
            # the demonstrations took 8-14 ms of a tick under the profiler (bench/ticks.py --profile)
            model = library.model(request.skill, method)
            duration = self._duration(model, method, request.skill, cycles, scale)
            return list(self._steps_from(replace(request, model=model, duration=duration)))
        return steps

    def _request(self) -> Request:
        """What planning needs from the blackboard and the robot, read now (on the tick thread); its model (None)
        and duration (0) are filled in by `plan`'s steps."""
        robot = self.robot()
        here = robot.commanded_pose()
        relative = bool(self.p("relative_start"))
        if relative and self.has("start"):
            raise NodeFailure("give either `start` or `relative_start`, not both")
        start = pose_parts(robot, self.p("start")) if self.has("start") else here
        start_min = _bounds(self.p("start_min")) if self.has("start_min") else None
        goal = pose_parts(robot, self.p("goal"), self.p("offset")) if self.has("goal") else None
        tilt = np.radians(self.p("max_tilt")) if self.has("max_tilt") else None
        fit = Fit(*(float(self.p(param)) if self.has(param) else None for param in ("speed", "acc")))
        return Request(robot, None, start, goal, 0.0, self.p("anchor"), tilt,
                       float(self.p("hold")), self.p("object") if self.has("object") else None, self.p("skill"),
                       relative, start_min, fit)

    def _steps_from(self, r: Request):
        parts, event = generate(r)
        # the motion's own first pose: `start` when given, the recorded one for a replay (which ignores it)
        first = (parts[0].position[0], parts[0].orientation[0])
        if not r.robot.starts_near(*first):
            yield move_step(TO_START, r.robot, *first, scene=self.scene)
        yield self._trajectory_step(r, parts[0])
        if event is not None:
            def closing():   # the glossary's closing for `object` (else fully), or open
                return (closing_for(self.context, r.object) if r.object else 0) if event else GRIPPER_OPEN
            yield gripper_step(f"{r.skill}: gripper {'close' if event else 'open'}", r.robot, closing)
            yield self._trajectory_step(r, parts[1])

    def _trajectory_step(self, r: Request, part: TcpTrajectory) -> Step:
        """A part of the motion, bent over what vision located in its way (`avoiding_step`)."""
        if self.scene is None:
            return trajectory_step(r.skill, r.robot, part)
        return avoiding_step(r.skill, r.robot, part, self.scene)

    @staticmethod
    def _duration(model, method: str, skill: str, cycles: float | None, scale: float) -> float:
        if cycles is not None:
            if not hasattr(model, "frequency"):
                raise NodeFailure(f"'cycles' applies to rhythmic skills; {skill} is {method}")
            return cycles / model.frequency
        return model.mean_duration * scale


@dataclass(frozen=True)
class Request:
    """A Skill's planning inputs, read on the tick thread (`generate` may then run in another)."""

    robot: object
    model: object
    start: tuple           # where the skill's motion starts
    goal: tuple | None     # the anchor's pose, offset applied
    duration: float        # s
    anchor: str            # "event" or "end"
    max_tilt: float | None  # rad
    hold: float            # s
    object: str | None     # what the gripper takes at a closing event
    skill: str
    relative_start: bool = False  # start at the end less the demos' mean span (`start`'s orientation kept)
    start_min: np.ndarray | None = None  # (3,) the start's lowest coordinates (-inf: none)
    fit: Fit = Fit()        # the node's speed and acc, with which the driver times the motion


def generate(r: Request) -> tuple[list[TcpTrajectory], bool | None]:
    """The trajectory parts to execute and the gripper event between them (True: close, False: open,
    None: a single part)."""
    displacement = event_to_end(r.model) if r.anchor == "event" else None
    end = r.goal
    if r.goal is not None and displacement is not None:
        end = (r.goal[0] + displacement[0], (Rotation.from_quat(r.goal[1]) * displacement[1]).as_quat())
    start = r.start
    if r.relative_start:
        span = r.model.default_goal.position - r.model.default_start.position
        start = ((r.model.default_goal.position if end is None else end[0]) - span, r.start[1])
    traj = r.model.generate(start=start, goal=end, duration=r.duration, dt=DT)
    position, rotations = traj.position, Rotation.from_quat(traj.orientation)
    event = gripper_event(traj.gripper) if displacement is not None or r.goal is None else None
    if r.goal is not None and event is not None:
        position, rotations = through(traj.t, position, rotations, event[0], r.goal[0],
                                      Rotation.from_quat(r.goal[1]))
    if (r.max_tilt is not None or r.hold > 0) and event is not None:
        raise NodeFailure("max_tilt and hold apply to skills without a gripper event (pouring)")
    if r.max_tilt is not None or r.hold > 0:
        position, rotations = limit_tilt(position, rotations, r.max_tilt, r.hold)
    if r.start_min is not None:
        position, rotations, k = within_bounds(position, rotations, r.start_min, None if event is None else event[0])
        event = None if event is None else (k, event[1])
    t = DT * np.arange(len(position))
    if event is None:
        return [TcpTrajectory(t, position, rotations.as_quat(), fit=r.fit)], None
    k = event[0]
    return [TcpTrajectory(t[:k + 1], position[:k + 1], rotations[:k + 1].as_quat(), fit=r.fit),
            TcpTrajectory(t[k:] - t[k], position[k:], rotations[k:].as_quat(), fit=r.fit)], event[1]
