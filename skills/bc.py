"""Behavioral Cloning: an MLP (sklearn MLPRegressor) from the z-scored state to the z-scored state
difference over one fit step; the goal-conditioned variant (default) takes the goal in, as goal - state,
so that it re-targets. The rollout iterates the network from the start and stops when the goal is reached
(or after `max_duration_factor` times the demos' mean duration, or when it leaves the demos' region
enlarged by half its size: BC has no convergence guarantee and can diverge far from the demos)."""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor

from .base import Endpoint, Episode, Learner, Progress
from .errors import SkillError, check
from .trajectory import min_jerk

PULL_RAMP = 0.05  # share of the demos' mean duration over which the spring towards the goal comes in
STEP_MARGIN = 1.5  # a rollout step is at most this times the demos' largest step, per feature


class BehaviorCloning(Learner):
    """Hyperparameters: hidden (layer sizes), max_iter (epochs), learning_rate, goal_conditioned,
    stop_tolerance (the goal is reached when every motion feature is within it: m and rad for poses),
    max_duration_factor, seed; noisy_copies, noise, correction: noise injection (DART-like) against
    compounding errors: `noisy_copies` copies of the demos with states perturbed by `noise` times each
    feature's range, whose targets take back `correction` of the perturbation per step; goal_gain (1/s):
    a spring towards the goal added to every step (the network learns the rest of the demos' steps), so
    the rollout converges on the goal; phase_input: the phase is an input (see `_inputs`). Measured on
    the PICK demos from the rest pose to 6 cube poses: without the phase the gripper came down 6.5 to
    11 cm beside the cube (the last 3 cm above it) and the closing sample missed the grasp by up to
    45 cm; with it, 1 to 2 mm beside it and 3.6 cm at most."""

    method = "bc"

    def __init__(self, hidden=(64, 64), max_iter: int = 200, learning_rate: float = 1e-3,
                 goal_conditioned: bool = True, stop_tolerance: float = 2e-3, max_duration_factor: float = 2.0,
                 noisy_copies: int = 4, noise: float = 0.02, correction: float = 0.2, goal_gain: float = 5.0,
                 phase_input: bool = True, seed: int = 0, **common):
        hidden = [int(h) for h in ([hidden] if np.isscalar(hidden) else hidden)]
        if not hidden or min(hidden) < 1 or int(max_iter) < 1:
            raise SkillError(f"bc: hidden layers and max_iter must be positive, got {hidden}, {max_iter}")
        for name, value in (("learning_rate", learning_rate), ("stop_tolerance", stop_tolerance),
                            ("max_duration_factor", max_duration_factor)):
            check("bc", name, value, float(value) > 0, "> 0")
        check("bc", "noisy_copies", noisy_copies, int(noisy_copies) >= 0, ">= 0")
        check("bc", "noise", noise, float(noise) >= 0, ">= 0")
        check("bc", "correction", correction, 0 <= float(correction) <= 1, "in [0, 1]")
        check("bc", "goal_gain", goal_gain, float(goal_gain) >= 0, ">= 0")
        super().__init__(hidden=hidden, max_iter=int(max_iter), learning_rate=float(learning_rate),
                         goal_conditioned=bool(goal_conditioned), stop_tolerance=float(stop_tolerance),
                         max_duration_factor=float(max_duration_factor), noisy_copies=int(noisy_copies),
                         noise=float(noise), correction=float(correction), goal_gain=float(goal_gain),
                         phase_input=bool(phase_input), seed=int(seed), **common)

    def _inputs(self, state: np.ndarray, goal: np.ndarray, phase: np.ndarray) -> np.ndarray:
        # the goal-conditioned policy sees the state relative to the goal: with a handful of demos, feeding
        # state and goal separately diverged at new goals (leave-one-out on 4 reaches: 0.77 m RMSE against
        # 0.05 m), while goal - state is invariant to moving start and goal together
        x = goal - state if self.hyperparameters["goal_conditioned"] else state
        # the phase (time over the demos' mean duration) tells the policy where it is in a motion that
        # passes the same relative state twice (a pick goes down to the cube and back up towards its goal)
        return np.column_stack([x, phase]) if self.hyperparameters["phase_input"] else x

    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        hp = self.hyperparameters
        rng = np.random.default_rng(hp["seed"])
        spread = np.ptp(np.vstack([ep.f for ep in episodes]), axis=0) * hp["noise"]
        xs_, dys_ = [], []
        for ep in episodes:
            for copy in range(hp["noisy_copies"] + 1):
                # noise injection: perturbed states learn to return towards the demo (an attractor)
                eps = rng.normal(0.0, 1.0, ep.f[:-1].shape) * spread if copy else 0.0
                phase = ep.t[:-1] / self.mean_duration
                xs_.append(self._inputs(ep.f[:-1] + eps, ep.goal.features, phase))
                dys_.append(np.diff(ep.f, axis=0) - hp["correction"] * eps
                            - self._pull(ep.f[:-1] + eps, ep.goal.features, phase))
        x, dy = np.vstack(xs_), np.vstack(dys_)
        self.x_mean, self.x_std = x.mean(axis=0), x.std(axis=0) + 1e-9
        self.y_mean, self.y_std = dy.mean(axis=0), dy.std(axis=0) + 1e-9
        xs, ys = (x - self.x_mean) / self.x_std, (dy - self.y_mean) / self.y_std
        mlp = MLPRegressor(hidden_layer_sizes=hp["hidden"], learning_rate_init=hp["learning_rate"],
                           batch_size=min(256, len(xs)), random_state=hp["seed"], max_iter=1, shuffle=True)
        # one epoch per partial_fit so that the CLI can show progress; stop like sklearn's fit does
        # (no improvement of the loss by tol over n_iter_no_change epochs)
        best, stale = np.inf, 0
        for epoch in range(hp["max_iter"]):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                mlp.partial_fit(xs, ys)
            progress((epoch + 1) / hp["max_iter"], f"bc epoch {epoch + 1} loss {mlp.loss_:.2e}")
            if mlp.loss_ < best - mlp.tol:
                best, stale = mlp.loss_, 0
            else:
                stale += 1
                if stale >= mlp.n_iter_no_change:
                    break
        self.coefs, self.intercepts = mlp.coefs_, mlp.intercepts_
        every = np.vstack([ep.f for ep in episodes])
        # no rollout step faster than the demos went (per feature, with a margin): at a goal beyond the
        # demos' the network's step can be several times that (a pick of a cube turned 46 deg: 1.4 rad/s
        # from the first sample), and slowing the whole motion to the limits for it took 28 s
        self.max_step = STEP_MARGIN * np.max([np.abs(np.diff(ep.f, axis=0)).max(axis=0) for ep in episodes], axis=0)
        margin = 0.5 * np.ptp(every, axis=0) + hp["stop_tolerance"]
        self.lower, self.upper = every.min(axis=0) - margin, every.max(axis=0) + margin

    def _pull(self, state: np.ndarray, goal: np.ndarray, phase) -> np.ndarray:
        """The spring part of a step: `goal_gain` (1/s) times the remaining displacement, over one fit step;
        with the phase as input it rises from 0 at the start to full at the demos' mean duration (minimum
        jerk), so that the motion starts from rest: at full strength from the first step, a pick from
        the rest pose started turning at 7.9 rad/s and was slowed to 23 s to fit the limits."""
        hp = self.hyperparameters
        gain = min(hp["goal_gain"] * hp["fit_dt"], 1.0)
        if hp["phase_input"]:
            gain = gain * np.reshape(min_jerk(np.clip(phase / PULL_RAMP, 0.0, 1.0)), (-1, 1) if np.ndim(phase) else ())
        return gain * (goal - state)

    def _step(self, state: np.ndarray, goal: np.ndarray, phase: float) -> np.ndarray:
        """One network step. Hand-written forward pass: sklearn's predict() re-validates its input on
        every call, which costs more than the network itself in a rollout of hundreds of steps."""
        h = (self._inputs(state[None], goal, np.array([phase]))[0] - self.x_mean) / self.x_std
        for w, b in zip(self.coefs[:-1], self.intercepts[:-1], strict=True):
            h = np.maximum(h @ w + b, 0.0)
        return (h @ self.coefs[-1] + self.intercepts[-1]) * self.y_std + self.y_mean

    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        hp = self.hyperparameters
        fit_dt = hp["fit_dt"]
        max_steps = int(hp["max_duration_factor"] * self.mean_duration / fit_dt)
        states = [start.features]
        state = start.features
        for i in range(max_steps):
            phase = i * fit_dt / self.mean_duration
            step = self._step(state, goal.features, phase) + self._pull(state, goal.features, phase)
            state = state + np.clip(step, -self.max_step, self.max_step)
            if np.any(state < self.lower) or np.any(state > self.upper):
                break  # diverging: left the demos' region enlarged by half its size on each side
            states.append(state)
            if np.all(np.abs(state - goal.features) <= hp["stop_tolerance"]) and (
                    not hp["phase_input"] or phase >= 1.0):
                break
        states = np.array(states)
        natural = np.arange(len(states)) * fit_dt
        total = natural[-1] if duration is None else float(duration)
        t = np.linspace(0.0, total, max(int(round(total / dt)), 1) + 1)
        return t, np.stack([np.interp(t * natural[-1] / total, natural, col) for col in states.T], axis=1)

    def _state(self) -> dict[str, np.ndarray]:
        state = {"x_mean": self.x_mean, "x_std": self.x_std, "y_mean": self.y_mean, "y_std": self.y_std,
                 "lower": self.lower, "upper": self.upper, "max_step": self.max_step}
        for i, (w, b) in enumerate(zip(self.coefs, self.intercepts, strict=True)):
            state[f"coef_{i}"], state[f"intercept_{i}"] = w, b
        return state

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        for name in ("x_mean", "x_std", "y_mean", "y_std", "lower", "upper", "max_step"):
            setattr(self, name, arrays[name])
        n = len(self.hyperparameters["hidden"]) + 1
        self.coefs = [arrays[f"coef_{i}"] for i in range(n)]
        self.intercepts = [arrays[f"intercept_{i}"] for i in range(n)]
