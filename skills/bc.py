"""Behavioral Cloning: an MLP (sklearn MLPRegressor) policy on a goal-relative state. The state is the
deviation d = y - l(phase) from the line l from start to goal (minimum-jerk along it, or with `line`
"demos" at the demos' mean progress along it: `_fit_progress`), the action the
rate dd/dphase; the rollout integrates it from d = 0 at the start over the duration, so that a new start
and goal are re-targeted as the line is moved. The deviation's x and y are taken in the motion's heading
frame (`_heading`): in the world frame the mixed preset's side pick (docs/tasks.md) came down 19.1 mm beside bottle_b.
What deviation is left at the end is taken out along the motion (weighted by the line's progress, from
0 at the start to 1 at the end), so that the motion ends on the goal
at the duration and its time base stays the demos' (the gripper profile follows the phase). It stops
early when it leaves the demos' region enlarged by half its size: BC has no convergence guarantee and
can diverge far from the demos.

Why this representation, measured in leave-one-out on the 8 PICK demos (EE: distance of the end from
the held-out goal): the policy before it (input goal - state and the phase, output the next step beside
a spring towards the goal, 64x64, 200 epochs at fit_dt 0.01 s: 29 s of training per fold) ended
0.5 to 47.7 mm from the goal (16 to 48 mm in 3 folds: it came within 2 mm of the goal near the demos'
end, then its steps, learned where the demos had stopped, carried it away), and with less training
(50 epochs, or 32x32, or fit_dt 0.04 s) it diverged in 2 to 5 folds (ends 20 to 52 cm away): the
held-out start, relative to the goal, lies outside what the other 7 demos show. The deviation from the
line starts at 0 for every demo and every new start and goal, so the policy begins where it was
trained: with it every fold ends on its held-out goal, RMSE 27.2 mm in the world frame (the DMP's 21.7;
docs/skills.md has the current tables), the gripper's closing position 0.7 to 2.9 cm from the held-out
demo's, 4 s of training per fold (defaults: 64x64, 50
epochs, 4 noisy copies at noise 0.1). 32x32 and 25 epochs: RMSE 29.5 mm in 2 to 3 s, but
collect_objects with the mixed preset (BC picks) scored 0.80 over seeds 3000-3004 (a cube placed
86 mm off after its pick), 1.00 with the defaults. Measured with a settling at the end instead of the
correction: 2 noisy copies 29.6 mm, the closing position 3.5 cm off in one fold; seed 1 34.6 mm.
Feeding the displacement goal - start in as well made it extrapolate (RMSE 0.56 m).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.interpolate import PchipInterpolator
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor

from .base import Endpoint, Episode, Learner, Progress
from .errors import SkillError, check
from .trajectory import min_jerk

RATE_MARGIN = 1.5  # a rollout's dd/dphase is at most this times the demos' largest, per feature
PROGRESS_KNOTS = 21  # phases at which line "demos" takes the demos' mean progress (PCHIP between them)


class BehaviorCloning(Learner):
    """Hyperparameters: hidden (layer sizes), max_iter (epochs at most; sklearn stops earlier when the
    loss improves by less than 1e-4 over 10 epochs), learning_rate, seed; noisy_copies, noise,
    correction: noise injection (DART-like) against compounding errors: `noisy_copies` copies of the
    demos with deviations perturbed by `noise` times each feature's range of deviation, whose targets
    take back `correction` of the perturbation per step; frame: "heading" (the deviations in the
    motion's heading frame, `_heading`) or "world"; line: "min_jerk" (the reference line's progress from
    start to goal a minimum-jerk profile over the whole duration) or "demos" (the demos' mean progress,
    `_fit_progress`; the leftover deviation at the end is then taken out at that pace too). BC's own fit_dt default is 0.02 s (at 0.01 s, twice as many samples
    and as redundant, PICK's leave-one-out trained 3.7 s per fold against 2.3, RMSE 31.9 mm against 29.9)."""

    method = "bc"

    def __init__(self, hidden=(64, 64), max_iter: int = 50, learning_rate: float = 1e-3,
                 noisy_copies: int = 4, noise: float = 0.1, correction: float = 0.2, seed: int = 0,
                 frame: str = "heading", line: str = "min_jerk", fit_dt: float = 0.02, **common):
        hidden = [int(h) for h in ([hidden] if np.isscalar(hidden) else hidden)]
        check("bc", "hidden", hidden, bool(hidden) and min(hidden) >= 1, "one or more positive layer sizes")
        check("bc", "max_iter", max_iter, int(max_iter) >= 1, ">= 1")
        check("bc", "seed", seed, int(seed) >= 0, ">= 0")
        check("bc", "learning_rate", learning_rate, float(learning_rate) > 0, "> 0")
        check("bc", "noisy_copies", noisy_copies, int(noisy_copies) >= 0, ">= 0")
        check("bc", "noise", noise, float(noise) >= 0, ">= 0")
        check("bc", "correction", correction, 0 <= float(correction) <= 1, "in [0, 1]")
        check("bc", "frame", frame, frame in ("heading", "world"), "'heading' or 'world'")
        check("bc", "line", line, line in ("min_jerk", "demos"), "'min_jerk' or 'demos'")
        super().__init__(hidden=hidden, max_iter=int(max_iter), learning_rate=float(learning_rate),
                         noisy_copies=int(noisy_copies), noise=float(noise), correction=float(correction),
                         seed=int(seed), frame=frame, line=line, fit_dt=fit_dt, **common)
        self._set_progress(None)

    def _heading(self, start: np.ndarray, goal: np.ndarray) -> tuple[float, float] | None:
        """(cos, sin) of the motion's heading frame: for pose skills the position's x and y turned about
        the vertical so that the horizontal start-to-goal displacement points along +x; None for none.
        The deviation from the line alone does not say which way the goal lies, so demos towards goals on
        different sides of the start (the side pick's bottles behind the carry pose, in every direction
        from it) look alike only in this frame. A skill whose start lies (nearly) straight above or below
        its goal has no heading to speak of: train it with frame "world"."""
        if not self.pose or self.hyperparameters["frame"] != "heading":
            return None
        dx, dy = (goal - start)[:2]
        norm = np.hypot(dx, dy)
        return None if norm < 1e-6 else (dx / norm, dy / norm)   # no horizontal motion: nothing to turn to

    @staticmethod
    def _turn(d: np.ndarray, heading: tuple[float, float] | None, back: bool = False) -> np.ndarray:
        """Deviations `d` (..., Dm) taken into (or `back` out of) the heading frame `heading`."""
        if heading is None:
            return d
        c, s = heading[0], -heading[1] if back else heading[1]
        out = np.array(d, dtype=float, copy=True)
        out[..., 0], out[..., 1] = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
        return out

    def _set_progress(self, knots: np.ndarray | None) -> None:
        """Sets `_progress(phase)`, the share of the way from start to goal the reference line has come:
        minimum jerk (`knots` None, line "min_jerk"), or PCHIP through the demos' mean progress at
        PROGRESS_KNOTS phases (line "demos")."""
        self.progress_knots = knots
        self._progress = min_jerk if knots is None else PchipInterpolator(np.linspace(0.0, 1.0, len(knots)), knots)

    def _line(self, start: np.ndarray, goal: np.ndarray, phase) -> np.ndarray:
        """The reference line from start to goal at `phase` (at `_progress`'s pace along it)."""
        return start + np.multiply.outer(self._progress(phase), goal - start)

    def _fit_progress(self, episodes: list[Episode]) -> np.ndarray:
        """Line "demos": the demos' mean progress from start to goal (the position's displacement from
        the start projected on the start-to-goal displacement), made non-decreasing from 0 to 1, at
        PROGRESS_KNOTS phases. A POUR's demos carry the bottle to the glass in their first third and
        tip it there; against a minimum-jerk line over the whole duration BC's learned deviation was
        largest just where the bottle tips, and its rollouts tipped the bottle 30 mm (leave-one-out
        mean) from where the held-out demo did, against 6 mm with this line (docs/skills.md)."""
        grid = np.linspace(0.0, 1.0, PROGRESS_KNOTS)
        shares = []
        for ep in episodes:
            span = (ep.goal.features - ep.start.features)[:3 if self.pose else None]
            if span @ span > 1e-12:
                moved = (ep.f[:, :len(span)] - ep.start.features[:len(span)]) @ span / (span @ span)
                shares.append(np.interp(grid, ep.t / ep.t[-1], moved))
        if not shares:
            raise SkillError("bc: line 'demos' needs demonstrations whose goal lies away from their start")
        # every demo's share is 0 at its start and 1 at its end; the running maximum keeps it >= 1 there
        progress = np.maximum.accumulate(np.clip(np.mean(shares, axis=0), 0.0, None))
        return progress / progress[-1]

    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        hp = self.hyperparameters
        rng = np.random.default_rng(hp["seed"])
        self._set_progress(self._fit_progress(episodes) if hp["line"] == "demos" else None)
        phases = [ep.t / ep.t[-1] for ep in episodes]
        deviations = [self._turn(ep.f - self._line(ep.start.features, ep.goal.features, p),
                                 self._heading(ep.start.features, ep.goal.features))
                      for ep, p in zip(episodes, phases, strict=True)]
        spread = np.ptp(np.vstack(deviations), axis=0) * hp["noise"]
        xs_, ys_ = [], []
        for phase, d in zip(phases, deviations, strict=True):
            for copy in range(hp["noisy_copies"] + 1):
                # noise injection: perturbed states learn to return towards the demo (an attractor)
                eps = rng.normal(0.0, 1.0, d[:-1].shape) * spread if copy else 0.0
                xs_.append(np.column_stack([d[:-1] + eps, phase[:-1]]))
                ys_.append((np.diff(d, axis=0) - hp["correction"] * eps) / np.diff(phase)[:, None])
        x, y = np.vstack(xs_), np.vstack(ys_)
        self.x_mean, self.x_std = x.mean(axis=0), x.std(axis=0) + 1e-9
        self.y_mean, self.y_std = y.mean(axis=0), y.std(axis=0) + 1e-9
        mlp = MLPRegressor(hidden_layer_sizes=hp["hidden"], learning_rate_init=hp["learning_rate"],
                           batch_size=min(256, len(x)), random_state=hp["seed"], max_iter=hp["max_iter"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            mlp.fit((x - self.x_mean) / self.x_std, (y - self.y_mean) / self.y_std)
        progress(1.0, f"bc {mlp.n_iter_} epochs, loss {mlp.loss_:.2e}")
        self.coefs, self.intercepts = mlp.coefs_, mlp.intercepts_
        # no rollout faster than the demos deviate (per feature, with a margin): at states the demos never
        # reached the network's output can be many times that
        self.max_rate = RATE_MARGIN * np.abs(np.vstack([np.diff(d, axis=0) / np.diff(p)[:, None] for p, d
                                                        in zip(phases, deviations, strict=True)])).max(axis=0)
        every = np.vstack([ep.f for ep in episodes])
        margin = 0.5 * np.ptp(every, axis=0)
        self.lower, self.upper = every.min(axis=0) - margin, every.max(axis=0) + margin

    def _rate(self, d: np.ndarray, phase: float) -> np.ndarray:
        """dd/dphase of the network at deviation d. Hand-written forward pass: sklearn's predict()
        re-validates its input on every call, which costs more than the network itself in a rollout of
        hundreds of steps."""
        h = (np.append(d, phase) - self.x_mean) / self.x_std
        for w, b in zip(self.coefs[:-1], self.intercepts[:-1], strict=True):
            h = np.maximum(h @ w + b, 0.0)
        rate = (h @ self.coefs[-1] + self.intercepts[-1]) * self.y_std + self.y_mean
        return np.clip(rate, -self.max_rate, self.max_rate)

    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        y0, g = start.features, goal.features
        tau = self.mean_duration if duration is None else float(duration)
        n = max(int(round(tau / self.hyperparameters["fit_dt"])), 2)
        # the demos' region enlarged by half its size, and as much around the start and goal asked for: a
        # PICK demo held out in leave-one-out starts turned 0.74 rad from its goal, at the edge of the
        # other demos' region
        margin = (self.upper - self.lower) / 4
        lower = np.minimum(self.lower, np.minimum(y0, g) - margin)
        upper = np.maximum(self.upper, np.maximum(y0, g) + margin)
        heading = self._heading(y0, g)
        line = self._line(y0, g, np.arange(n + 1) / n)
        deviations = [np.zeros_like(y0)]
        for i in range(n):
            d = deviations[-1] + self._rate(deviations[-1], i / n) / n
            state = line[i + 1] + self._turn(d, heading, back=True)
            if np.any(state < lower) or np.any(state > upper):
                break  # diverging: the motion ends here
            deviations.append(d)
        phase = np.arange(len(deviations)) / n
        d = np.array(deviations)
        if len(deviations) == n + 1:
            # the end on the goal: settling the leftover deviation after the duration instead (decaying at
            # 5/s, as the version before did) put the gripper event, which follows the phase, 15 % late
            # behind the descent, and collect_objects' picks pushed the cubes (2 of 5 seeds failed)
            d = d - np.multiply.outer(self._progress(phase), d[-1])
        t_natural = phase * tau
        t = np.linspace(0.0, t_natural[-1], max(int(round(t_natural[-1] / dt)), 1) + 1)
        states = self._line(y0, g, phase) + self._turn(d, heading, back=True)
        return t, np.stack([np.interp(t, t_natural, col) for col in states.T], axis=1)

    def _state(self) -> dict[str, np.ndarray]:
        state = {"x_mean": self.x_mean, "x_std": self.x_std, "y_mean": self.y_mean, "y_std": self.y_std,
                 "lower": self.lower, "upper": self.upper, "max_rate": self.max_rate}
        for i, (w, b) in enumerate(zip(self.coefs, self.intercepts, strict=True)):
            state[f"coef_{i}"], state[f"intercept_{i}"] = w, b
        if self.progress_knots is not None:
            state["progress_knots"] = self.progress_knots
        return state

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        for name in ("x_mean", "x_std", "y_mean", "y_std", "lower", "upper", "max_rate"):
            setattr(self, name, arrays[name])
        n = len(self.hyperparameters["hidden"]) + 1
        self.coefs = [arrays[f"coef_{i}"] for i in range(n)]
        self.intercepts = [arrays[f"intercept_{i}"] for i in range(n)]
        self._set_progress(arrays["progress_knots"] if self.hyperparameters["line"] == "demos" else None)
