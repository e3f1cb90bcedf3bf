"""Discrete Dynamic Movement Primitive, one transformation system per motion feature.

Transformation system (tau: duration, s: phase from 1 decaying to ~0, tau ds/dt = -alpha_s s):

    pastor (Hoffmann/Pastor 2009):  tau dv/dt = K (g - y) - D v - K (g - y0) s + K f(s),   tau dy/dt = v
    classic (Ijspeert 2002):        tau dv/dt = K (g - y) - D v + (g - y0) f(s)

with f(s) = s * sum_i psi_i(s) w_i / sum_i psi_i(s). The classic forcing term scales with g - y0, so a
feature that starts and ends at the same value makes its fitted weights blow up (division by ~0) and a
new goal changes the shape wildly; the Pastor form has no such division. The default is "pastor":
measured in tests/skills/test_skills_learners.py (test_dmp_pastor_does_not_blow_up_when_start_equals_end) and bench/skills.py.

Demos that all oscillate (a SHAKE) are learned from their phase-aligned mean
(`rhythmic.phase_aligned_mean`): fitted as they are, demos shaking out of phase average out (the DMP
learned on data/demos/shake shook 3.3 mm for their 4.9 to 6.6; aligned, within 5 % of their mean). Other
demos are fitted together as they are.

Rollout: once the phase is known, the system is linear time-invariant in (y, v) with a known input. It is
discretised once per call with a first-order hold (scipy.signal.cont2discrete, exact for inputs linear
between samples), turned into a transfer function and run through scipy.signal.lfilter over all features
at once: no Python loop per step. The rollout runs at dt / SUBSTEPS internally. Because the system is
linear, the goal term and the forcing term are filtered as separate columns and combined afterwards.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import signal

from .base import Endpoint, Episode, Learner, Progress
from .errors import SkillError, check
from .rhythmic import phase_aligned_mean

SUBSTEPS = 1  # internal steps per output step; 1 already beats 1 ms Euler (tests/skills/test_skills_learners.py)


MAX_BASIS = 2000  # basis functions per dimension: 50 by default, 2000 already over-fits 10 ms demos


class DMP(Learner):
    """Discrete DMP. Hyperparameters: n_basis, alpha (D = alpha, K = alpha^2 / 4: critically damped),
    alpha_s (phase decay; s(1) = exp(-alpha_s)), formulation "pastor" | "classic", regularization (ridge),
    goal_correction: the phase has not decayed to 0 at t = tau, so the plain rollout stops short of a new
    goal by a few percent of the change in displacement; being linear, the system is fed the goal that
    makes it end exactly on g at tau (for the demos' own goals the correction is ~0); derivative_window
    (s): the span of the Savitzky-Golay fit giving the demos' velocity and acceleration."""

    method = "dmp"

    def __init__(self, n_basis: int = 50, alpha: float = 25.0, alpha_s: float = 4.0,
                 formulation: str = "pastor", regularization: float = 1e-8, goal_correction: bool = True,
                 derivative_window: float = 0.1, **common):
        if formulation not in ("pastor", "classic"):
            raise SkillError(f"dmp: formulation must be 'pastor' or 'classic', got {formulation!r}")
        check("dmp", "n_basis", n_basis, 2 <= int(n_basis) <= MAX_BASIS, f"2 to {MAX_BASIS}")
        for name, value in (("alpha", alpha), ("alpha_s", alpha_s)):
            check("dmp", name, value, float(value) > 0, "> 0")
        for name, value in (("regularization", regularization), ("derivative_window", derivative_window)):
            check("dmp", name, value, float(value) >= 0, ">= 0")
        super().__init__(n_basis=int(n_basis), alpha=float(alpha), alpha_s=float(alpha_s),
                         formulation=formulation, regularization=float(regularization),
                         goal_correction=bool(goal_correction), derivative_window=float(derivative_window),
                         **common)

    # ---- the pieces --------------------------------------------------------------------------------
    @property
    def _gains(self) -> tuple[float, float]:
        alpha = self.hyperparameters["alpha"]
        return alpha * alpha / 4.0, alpha

    def _basis(self, s: np.ndarray) -> np.ndarray:
        """Normalised, phase-weighted basis (N, n_basis): s * psi_i(s) / sum psi(s)."""
        n, alpha_s = self.hyperparameters["n_basis"], self.hyperparameters["alpha_s"]
        centres = np.exp(-alpha_s * np.linspace(0.0, 1.0, n))
        widths = 1.0 / np.diff(centres) ** 2
        widths = np.append(widths, widths[-1])
        exponent = -widths * (s[:, None] - centres) ** 2
        # exp only where it is not negligible (e^-40 ~ 4e-18 of a neighbouring centre's ~1): about a
        # quarter of the entries at 50 centres, and exp was most of the fit's time (1.5 of 2.6 ms at 1000x50)
        psi = np.exp(exponent, out=np.zeros_like(exponent), where=exponent > -40.0)
        return psi * (s / (psi.sum(axis=1) + 1e-300))[:, None]

    def _phase(self, t: np.ndarray, tau: float) -> np.ndarray:
        return np.exp(-self.hyperparameters["alpha_s"] * t / tau)

    def _derivatives(self, f: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """dy/dt and d2y/dt2 of uniform samples: a cubic Savitzky-Golay fit over `derivative_window`
        seconds (finite differences when that is under 5 samples). Differentiating twice amplifies
        measurement noise by 1/dt^2: on the noisy 2-D shapes of bench/skills.py finite differences
        reproduce the demos 2 to 10 times worse than the 0.1 s window."""
        samples = min(int(round(self.hyperparameters["derivative_window"] / dt)) // 2 * 2 + 1,
                      (len(f) - 1) // 2 * 2 + 1)
        if samples < 5:
            v = np.gradient(f, dt, axis=0, edge_order=2)
            return v, np.gradient(v, dt, axis=0, edge_order=2)
        first, second = _savgol_operators(samples)
        return _savgol(f, first) / dt, _savgol(f, second) / dt**2

    # ---- fitting -----------------------------------------------------------------------------------
    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        aligned = phase_aligned_mean(episodes) if len(episodes) > 1 else None
        if aligned is not None:  # oscillating demos (SHAKE): their phase-aligned mean, not their blur
            episodes = [aligned]
        k, d = self._gains
        classic = self.hyperparameters["formulation"] == "classic"
        rows, targets = [], []
        for ep in episodes:
            tau = ep.t[-1]
            dt = ep.t[1] - ep.t[0]
            y0, g = ep.f[0], ep.f[-1]
            velocity, acceleration = self._derivatives(ep.f, dt)
            v, dv = tau * velocity, tau * tau * acceleration  # v = tau dy/dt, tau dv/dt
            s = self._phase(ep.t, tau)
            if classic:
                scale = g - y0
                scale = np.where(np.abs(scale) < 1e-10, 1e-10, scale)
                targets.append((dv - k * (g - ep.f) + d * v) / scale)
            else:
                targets.append((dv + d * v) / k - (g - ep.f) + (g - y0) * s[:, None])
            rows.append(self._basis(s))
        phi, target = np.vstack(rows), np.vstack(targets)
        lam = self.hyperparameters["regularization"] * len(phi)
        self.weights = np.linalg.solve(phi.T @ phi + lam * np.eye(phi.shape[1]), phi.T @ target)
        progress(1.0, "dmp fitted")

    # ---- rollout -----------------------------------------------------------------------------------
    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        tau = self.mean_duration if duration is None else float(duration)
        n = int(round(tau / dt)) + 1
        t = np.linspace(0.0, tau, n)
        return t, self.rollout(start.features, goal.features, tau, t)

    def rollout(self, y0: np.ndarray, g: np.ndarray, tau: float, t: np.ndarray) -> np.ndarray:
        """Positions (len(t), Dm) at times `t` (uniform, from 0) of the DMP from rest at y0 towards g."""
        k, d = self._gains
        fine_dt = (t[1] - t[0]) / SUBSTEPS
        fine_t = np.arange((len(t) - 1) * SUBSTEPS + 1) * fine_dt
        s = self._phase(fine_t, tau)
        forcing = self._basis(s) @ self.weights
        # In the deviation e = y - y0 from rest, tau^2 e'' + D tau e' + K e = u is linear, so e is the sum
        # of the responses to the input's parts: a unit goal term (column 0) and the forcing term.
        if self.hyperparameters["formulation"] == "classic":
            u = np.column_stack([np.full(len(s), k), forcing])
        else:
            u = np.column_stack([k * (1.0 - s), k * forcing])
        e = _response(k, d, tau, fine_dt, u)[::SUBSTEPS]
        unit, forced = e[:, :1], e[:, 1:]
        if self.hyperparameters["formulation"] == "classic":
            gain = unit + forced  # e = (g - y0) (unit + forced)
            if self.hyperparameters["goal_correction"]:
                end = gain[-1]
                gain = gain / np.where(np.abs(end) > 0.1, end, 1.0)
            return y0 + (g - y0) * gain
        displacement = g - y0
        if self.hyperparameters["goal_correction"]:
            # the goal fed to the system such that y(tau) = g exactly (the phase has not reached 0 at tau)
            displacement = (g - y0 - forced[-1]) / unit[-1, 0]
        return y0 + displacement * unit + forced

    def _state(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights}

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        weights = arrays["weights"]
        n_basis = self.hyperparameters["n_basis"]
        if weights.ndim != 2 or weights.shape[0] != n_basis:  # the sizes come from the file: check them first
            raise ValueError(f"weights of shape {weights.shape} for n_basis {n_basis}")
        self.weights = weights


@lru_cache(maxsize=64)
def _savgol_operators(window: int) -> tuple[np.ndarray, np.ndarray]:
    """(window, window) operators of the first and second derivative (per sample step) of the cubic
    fitted by least squares to `window` samples, evaluated at each of them (row i: at sample i):
    scipy's savgol_filter(mode="interp") in one matrix, the middle row in the interior and the edge rows
    at the ends. Unit step, so that demos resampled at slightly different steps share them."""
    x = np.arange(window) - window // 2
    fit = np.linalg.pinv(np.vander(x, 4, increasing=True))  # samples -> the cubic's coefficients
    ones, zeros = np.ones(window), np.zeros(window)
    return (np.column_stack([zeros, ones, 2 * x, 3 * x**2]) @ fit,
            np.column_stack([zeros, zeros, 2 * ones, 6 * x]) @ fit)


def _savgol(f: np.ndarray, op: np.ndarray) -> np.ndarray:
    """savgol_filter(f, len(op), 3, deriv, mode="interp", axis=0) at unit step, `op` one of
    `_savgol_operators`: the same numbers (to 1e-12) in a sixth of the time, as scipy fits both edges
    with a least-squares polynomial on every call (2.3 of 3.8 ms for 1000 x 6 samples, twice per fit)."""
    window, half = len(op), len(op) // 2
    out = np.empty_like(f)
    out[half:len(f) - half] = sliding_window_view(f, window, axis=0) @ op[half]
    out[:half], out[len(f) - half:] = op[:half] @ f[:window], op[half + 1:] @ f[-window:]
    return out


@lru_cache(maxsize=64)
def _filters(k: float, d: float, tau: float, dt: float):
    """FOH and ZOH transfer functions (b, a) of the system at step dt (cached: repeated durations reuse them)."""
    a = np.array([[0.0, 1.0 / tau], [-k / tau, -d / tau]])  # state (e, v), v = tau de/dt
    b = np.array([[0.0], [1.0 / tau]])
    c = np.array([[1.0, 0.0]])
    return [(num[0], den) for num, den in
            (signal.ss2tf(*signal.cont2discrete((a, b, c, np.zeros((1, 1))), dt, method=m)[:4]) for m in ("foh", "zoh"))]


def _response(k: float, d: float, tau: float, dt: float, u: np.ndarray) -> np.ndarray:
    """Exact-at-samples response e (N, C) from rest of tau^2 e'' + D tau e' + K e = u for inputs u (N, C)
    linear between samples: a step of u[0] (ZOH, exact for a constant) plus FOH for u - u[0]."""
    (foh_b, foh_a), (zoh_b, zoh_a) = _filters(k, d, float(tau), float(dt))
    step = signal.lfilter(zoh_b, zoh_a, np.ones(len(u)))
    return signal.lfilter(foh_b, foh_a, u - u[0], axis=0) + np.outer(step, u[0])
