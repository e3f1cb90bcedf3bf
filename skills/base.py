"""`Learner`: what every method shares: demo preparation, the pose encoding, start/goal parsing, the
gripper channel, and model-file state.

Pose demos are learned as 6 motion features per sample: the position and the orientation's log map
relative to that demo's final (goal) orientation, so the goal orientation is always the zero vector and
re-targeting the orientation is re-targeting a 3-D point. Generic demos are learned as they are.

The gripper is not learned: it is replayed against the phase. Every learner's output gets the mean
gripper profile of the demos (aligned on phase [0, 1]) stretched over the generated duration. A gripper
command is a step (open, close), which smooth learners blur and overshoot, and what matters is when it
closes within the motion.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .demos import Demo, weighted
from .errors import SkillError
from .model_file import non_finite_arrays, save_model
from .preprocess import align, resample, trim_idle
from .rotations import continuous_quaternions, exp_map, log_map, parse_pose, parse_vector
from .trajectory import Trajectory

Progress = Callable[[float, str], None]
GRIPPER_PHASES = 201
MAX_FIT_SAMPLES = 200_000  # samples of one resampled demo: 2000 s at the default 10 ms


@dataclass(frozen=True)
class Endpoint:
    """A start or goal: its motion features (Dm,) and, for poses, its position and rotation."""

    features: np.ndarray
    position: np.ndarray | None = None
    rotation: Rotation | None = None


@dataclass(frozen=True)
class Episode:
    """One prepared demo: uniform times `t` from 0, motion features `f` (N, Dm), start and goal."""

    t: np.ndarray
    f: np.ndarray
    start: Endpoint
    goal: Endpoint


class Learner:
    """Base of DMP, GMMGMR, BehaviorCloning, RhythmicDMP and Replay.

    Subclasses set `method`, take their hyperparameters as keyword arguments (stored in
    `self.hyperparameters`, saved in model files) and implement `_fit`, `_generate`, `_state`, `_load_state`.
    Common ones: `fit_dt` (resampling step, s), `trim` (drop idle runs at the start and end) and
    `min_idle` (s: the shortest run that counts as idle, `preprocess.trim_idle`), `correction_weight` (how
    many times a person's correction counts: `demos.weighted`; 1 by default, as a demonstration).
    """

    method = ""

    def __init__(self, *, fit_dt: float = 0.01, trim: bool = True, min_idle: float = 0.5,
                 correction_weight: int = 1, **hyperparameters):
        if not fit_dt > 0:
            raise SkillError(f"{self.method}: fit_dt must be > 0, got {fit_dt}")
        if not min_idle >= 0:
            raise SkillError(f"{self.method}: min_idle must be >= 0 s, got {min_idle}")
        if isinstance(correction_weight, bool) or not (isinstance(correction_weight, int) and correction_weight >= 1):
            raise SkillError(f"{self.method}: correction_weight must be an integer >= 1, got {correction_weight!r}")
        self.hyperparameters = {"fit_dt": fit_dt, "trim": trim, "min_idle": float(min_idle),
                                "correction_weight": correction_weight, **hyperparameters}
        self.fitted = False

    # ---- fitting -------------------------------------------------------------------------------
    def fit(self, demos: list[Demo] | Demo, progress: Progress | None = None):
        """Learn from demos (all pose or all generic with one dimension); returns self."""
        demos = [demos] if isinstance(demos, Demo) else list(demos)
        if not demos:
            raise SkillError(f"{self.method}: no demonstrations to learn from")
        kinds = {(d.pose, d.dim) for d in demos}
        if len(kinds) > 1:
            raise SkillError(f"{self.method}: demos mix kinds or dimensions: "
                             + ", ".join(f"{d.source} ({'pose' if d.pose else f'{d.dim}-D'})" for d in demos))
        started = time.perf_counter()
        self.pose, self.dim = demos[0].pose, demos[0].dim
        hp = self.hyperparameters
        training = weighted(demos, hp["correction_weight"])   # the demos, each correction `weight` times
        trimmed = [trim_idle(d, min_idle=hp["min_idle"]) if hp["trim"] else d for d in training]
        shortest = min(trimmed, key=lambda d: d.duration)
        if hp["fit_dt"] > shortest.duration / 4:  # resampled at it, the demo would keep 5 samples or fewer
            raise SkillError(f"{self.method}: fit_dt {hp['fit_dt']:g} s is more than a quarter of the shortest "
                             f"demonstration's motion ({shortest.duration:.3g} s: {shortest.source})")
        for d in trimmed:  # before anything is allocated: a time column in microseconds, a fit_dt of 1e-7
            if d.duration / hp["fit_dt"] > MAX_FIT_SAMPLES:
                raise SkillError(f"{self.method}: {d.source} lasts {d.duration:.4g} s: at fit_dt {hp['fit_dt']:g} s "
                                 f"that is {d.duration / hp['fit_dt']:.3g} samples, more than {MAX_FIT_SAMPLES} "
                                 "(is its time column in seconds?)")
        prepared = [resample(d, hp["fit_dt"]) for d in trimmed]
        episodes = [self._episode(d) for d in prepared]
        self.mean_duration = float(np.mean([d.duration for d in prepared]))
        self.recorded_duration = float(np.mean([d.duration for d in training]))
        # where the motion lay in the recorded time: shares of each demo's duration idle before and after
        self.idle_shares = np.mean([[(m.t[0] - d.t[0]) / d.duration, (d.t[-1] - m.t[-1]) / d.duration]
                                    for m, d in zip(trimmed, training, strict=True)], axis=0)
        self.default_start = _mean_endpoint([e.start for e in episodes], self.pose)
        self.default_goal = _mean_endpoint([e.goal for e in episodes], self.pose)
        if self.pose:
            self.gripper_profile = align(prepared, GRIPPER_PHASES)[1][:, :, 7].mean(axis=0)
        self._fit(episodes, progress or (lambda fraction, message: None))
        bad = non_finite_arrays({**self.common_state(), **self._state()})
        if bad:  # e.g. one value of 1e308 in a demo overflows the velocities: no silently poisoned model
            raise SkillError(f"{self.method}: training gave non-finite {', '.join(bad)} (a demonstration value "
                             "too large?): " + ", ".join(d.source for d in demos))
        self.training_time = time.perf_counter() - started
        self.demo_hashes = [d.sha256 for d in demos]
        self.demo_sources = [d.source for d in demos]
        self.fitted = True
        return self

    def _episode(self, demo: Demo) -> Episode:
        t = demo.t - demo.t[0]
        if not self.pose:
            return Episode(t, demo.y.copy(), Endpoint(demo.y[0].copy()), Endpoint(demo.y[-1].copy()))
        rotations = Rotation.from_quat(demo.y[:, 3:7])
        goal_rot = rotations[-1]
        f = np.column_stack([demo.y[:, :3], log_map(rotations, goal_rot)])
        start = Endpoint(f[0].copy(), demo.y[0, :3].copy(), rotations[0])
        goal = Endpoint(np.concatenate([demo.y[-1, :3], np.zeros(3)]), demo.y[-1, :3].copy(), goal_rot)
        return Episode(t, f, start, goal)

    # ---- generating ----------------------------------------------------------------------------
    def generate(self, start=None, goal=None, duration: float | None = None, dt: float = 0.01,
                 span: str = "motion") -> Trajectory:
        """A trajectory from `start` to `goal` lasting `duration` s, step `dt`.

        For pose skills start and goal are poses: (position (3,), quaternion xyzw (4,)), a 7-vector or a
        dict with `position` and `orientation`; None means the demos' mean start or goal. For generic
        skills they are D-vectors.

        `span` says which time the trajectory covers (and `duration` measures), as `Trajectory.motion` records:
        "motion": the motion alone, the idle samples trimmed from the demos left out (default duration:
        the demos' mean motion duration `mean_duration`); "recorded": the demos' own time base, the motion
        placed where it lay in the recorded demos, start held before and goal after it (default duration:
        the demos' mean recorded duration). Without trimming (`trim=False`) the two are the same.
        """
        if not self.fitted:
            raise SkillError(f"{self.method}: generate() before fit() or load_model()")
        if span not in ("motion", "recorded"):
            raise SkillError(f"{self.method}: span must be 'motion' or 'recorded', got {span!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise SkillError(f"{self.method}: dt must be a positive number of seconds, got {dt!r}")
        if duration is not None and not (np.isfinite(duration) and duration >= 2 * dt):
            raise SkillError(f"{self.method}: duration must be at least 2 dt = {2 * dt} s, got {duration!r}")
        goal_ep = self._endpoint(goal, "goal", self.default_goal, None)
        start_ep = self._endpoint(start, "start", self.default_start, goal_ep)
        if span == "motion":
            t, f = self._generate(start_ep, goal_ep, duration, dt)
            return self._trajectory(t, f, goal_ep, (0.0, float(t[-1])))
        total = self.recorded_duration if duration is None else float(duration)
        before, after = self.idle_shares * total
        t_motion, f_motion = self._generate(start_ep, goal_ep, max(total - before - after, 2 * dt), dt)
        t = np.linspace(0.0, total, max(int(round(total / dt)), 2) + 1)
        # np.interp holds the first and last generated samples outside the motion
        f = np.stack([np.interp(t - before, t_motion, col) for col in f_motion.T], axis=1)
        return self._trajectory(t, f, goal_ep, (float(before), float(before + t_motion[-1])))

    def _endpoint(self, value, what: str, default: Endpoint, goal: Endpoint | None) -> Endpoint:
        """Parse a start or goal; the start's orientation features are taken relative to the goal."""
        if not self.pose:
            return default if value is None else Endpoint(parse_vector(value, self.dim, f"{self.method} {what}"))
        if value is None:
            position, rotation = default.position, default.rotation
        else:
            position, rotation = parse_pose(value, f"{self.method} {what}")
        reference = rotation if goal is None else goal.rotation
        features = np.concatenate([position, log_map(rotation, reference).reshape(3)])
        return Endpoint(features, position, rotation)

    def _trajectory(self, t: np.ndarray, f: np.ndarray, goal: Endpoint, motion: tuple[float, float]) -> Trajectory:
        if not self.pose:
            return Trajectory(t, f, pose=False, motion=motion)
        quats = continuous_quaternions(exp_map(f[:, 3:6], goal.rotation).as_quat())
        grid = np.linspace(0.0, 1.0, len(self.gripper_profile))
        gripper = np.interp((t - motion[0]) / (motion[1] - motion[0]), grid, self.gripper_profile)
        return Trajectory(t, np.column_stack([f[:, :3], quats, gripper]), pose=True, motion=motion)

    # ---- subclass hooks ------------------------------------------------------------------------
    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        raise NotImplementedError

    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        """Return (t (M,) from 0, motion features (M, Dm))."""
        raise NotImplementedError

    def _state(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        raise NotImplementedError

    # ---- model files ---------------------------------------------------------------------------
    def save(self, path, skill: str | None = None) -> None:
        """Write the model to a `.npz` file atomically (see `skills.model_file`)."""
        save_model(self, path, skill)

    def common_state(self) -> dict[str, np.ndarray]:
        state = {"mean_duration": np.array(self.mean_duration),
                 "recorded_duration": np.array(self.recorded_duration), "idle_shares": self.idle_shares,
                 "default_start": _endpoint_vector(self.default_start, self.pose),
                 "default_goal": _endpoint_vector(self.default_goal, self.pose)}
        if self.pose:
            state["gripper_profile"] = self.gripper_profile
        return state

    def load_common_state(self, arrays: dict[str, np.ndarray], pose: bool, dim: int) -> None:
        self.pose, self.dim = pose, dim
        self.mean_duration = float(arrays["mean_duration"])
        self.recorded_duration, self.idle_shares = float(arrays["recorded_duration"]), arrays["idle_shares"]
        if pose:
            self.gripper_profile = arrays["gripper_profile"]
            self.default_goal = self._endpoint(arrays["default_goal"], "goal", None, None)
            self.default_start = self._endpoint(arrays["default_start"], "start", None, self.default_goal)
        else:
            self.default_goal, self.default_start = Endpoint(arrays["default_goal"]), Endpoint(arrays["default_start"])
        self.fitted = True


def _mean_endpoint(endpoints: list[Endpoint], pose: bool) -> Endpoint:
    if not pose:
        return Endpoint(np.mean([e.features for e in endpoints], axis=0))
    rotation = Rotation.concatenate([e.rotation for e in endpoints]).mean()
    position = np.mean([e.position for e in endpoints], axis=0)
    return Endpoint(np.concatenate([position, np.zeros(3)]), position, rotation)


def _endpoint_vector(endpoint: Endpoint, pose: bool) -> np.ndarray:
    if not pose:
        return endpoint.features
    return np.concatenate([endpoint.position, endpoint.rotation.as_quat()])
