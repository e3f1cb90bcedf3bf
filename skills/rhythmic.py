"""Rhythmic skills (SHAKE): a Fourier movement primitive.

Learned from the demos: the fundamental frequency (FFT peak, above `min_frequency`, of the feature that
oscillates most, refined by least squares), each feature's amplitude and phase per harmonic (least squares
over the part of each demo where it oscillates at least half as much as at its peak, phases aligned across
demos on the first harmonic of that feature) and the oscillation's centre offset from the start. Motion
slower than `min_frequency` (reaching the shaking pose, lifting the glass) is filtered out first
(zero-phase Butterworth high-pass), so it neither hides the frequency nor biases the fit. Generated:

    y(t) = base(t) + envelope(t) * (offset + sum_h a_h cos(h w t) + b_h sin(h w t))

where base moves from start to goal with a minimum-jerk profile (goal defaults to the start: shaking in
place) and the envelope rises and falls with minimum-jerk ramps of `ramp_cycles` periods, so position,
velocity and acceleration start and end smoothly. The number of cycles is a hyperparameter (`cycles`,
None: as demonstrated); a given `duration` overrides it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import butter, hilbert, sosfiltfilt

from .base import Endpoint, Episode, Learner, Progress
from .errors import SkillError, check
from .trajectory import min_jerk

STEADY = 0.9  # the fit uses the span where the oscillation's envelope is at least this share of its peak
TREND_TERMS = 3  # 1, t, t^2: the slow motion fitted beside the harmonics over that span


def _design(t: np.ndarray, omega: float, harmonics: int) -> np.ndarray:
    """Columns 1, cos(h w t), sin(h w t) for h = 1..harmonics."""
    h = np.arange(1, harmonics + 1)
    return np.column_stack([np.ones_like(t), np.cos(np.outer(t, h * omega)), np.sin(np.outer(t, h * omega))])


def _fit_design(t: np.ndarray, omega: float, harmonics: int) -> np.ndarray:
    """A quadratic trend (the slow motion under the oscillation) beside the Fourier columns of `_design`."""
    return np.column_stack([np.vander(t - t.mean(), TREND_TERMS, increasing=True), _design(t, omega, harmonics)[:, 1:]])


def _residual(t, y, omega, harmonics) -> float:
    a = _fit_design(t, omega, harmonics)
    return float(np.sum((y - a @ np.linalg.lstsq(a, y, rcond=None)[0]) ** 2))


def estimate_frequency(t: np.ndarray, y: np.ndarray, harmonics: int, min_frequency: float = 0.0,
                       oscillation: np.ndarray | None = None) -> float:
    """Angular frequency (rad/s) of a uniformly sampled signal y (N,): the windowed FFT peak of
    `oscillation` (y with the slow motion filtered out; y itself by default) at or above `min_frequency`
    (Hz), refined by least squares on y with a trend."""
    dt = t[1] - t[0]
    osc = y if oscillation is None else oscillation
    centred = (osc - osc.mean()) * np.hanning(len(osc))
    n = 8 * len(y)
    spectrum = np.abs(np.fft.rfft(centred, n))
    freqs = np.fft.rfftfreq(n, dt)
    band = np.flatnonzero(freqs >= max(min_frequency, freqs[1]))
    peak = freqs[band[np.argmax(spectrum[band])]] if band.size else 0.0
    if peak <= 0 or spectrum[band].max() <= 1e-12:
        raise SkillError("rhythmic: the demonstration does not oscillate")
    # within half a bin of the peak, and not below min_frequency: over a short span a bin is wide, and
    # a search down to a whole bin below reached half the frequency, where the second harmonic fits the
    # oscillation as well (one SHAKE demo: 1.16 Hz for 2.30 Hz, which pulled the model to 2.16 Hz)
    half_bin = 0.5 / (len(y) * dt)
    result = minimize_scalar(lambda f: _residual(t, y, 2 * np.pi * f, harmonics),
                             bounds=(max(peak - half_bin, min_frequency, 1e-3), peak + half_bin), method="bounded")
    return 2 * np.pi * result.x


def measure_oscillation(t: np.ndarray, y: np.ndarray, min_frequency: float = 1.5) -> tuple[float, float]:
    """(frequency in Hz, amplitude) of the oscillation in a uniformly sampled y (N, D), as a person would
    read them off a plot: motion slower than `min_frequency` (Hz) filtered out, the direction it
    oscillates along (the principal axis of what is left), and over the span where its envelope is at
    least STEADY of its peak, the frequency (`estimate_frequency`) and the first harmonic's amplitude (least
    squares beside a trend, so the filter does not shrink it)."""
    sos = butter(4, min_frequency, btype="highpass", fs=1.0 / (t[1] - t[0]), output="sos")
    osc = sosfiltfilt(sos, y, axis=0)
    axis = np.linalg.svd(osc - osc.mean(axis=0), full_matrices=False)[2][0]
    along, raw = osc @ axis, y @ axis
    envelope = np.abs(hilbert(along))
    span = np.flatnonzero(envelope >= STEADY * envelope.max())
    ts, lo, hi = t[span[0]:span[-1] + 1], span[0], span[-1] + 1
    omega = estimate_frequency(ts, raw[lo:hi], 1, min_frequency, along[lo:hi])
    c = np.linalg.lstsq(_fit_design(ts, omega, 1), raw[lo:hi], rcond=None)[0]
    return omega / (2 * np.pi), float(np.hypot(c[TREND_TERMS], c[TREND_TERMS + 1]))


class RhythmicDMP(Learner):
    """Fourier primitive for periodic skills. Hyperparameters: harmonics, cycles, ramp_cycles and
    min_frequency (Hz: slower motion in the demos is not part of the oscillation)."""

    method = "rhythmic"

    def __init__(self, harmonics: int = 3, cycles: float | None = None, ramp_cycles: float = 1.0,
                 min_frequency: float = 1.5, **common):
        if int(harmonics) < 1:
            raise SkillError(f"rhythmic: harmonics must be at least 1, got {harmonics}")
        if not float(min_frequency) > 0:
            raise SkillError(f"rhythmic: min_frequency must be positive, got {min_frequency}")
        check("rhythmic", "cycles", cycles, cycles is None or float(cycles) > 0, "> 0 or None")
        check("rhythmic", "ramp_cycles", ramp_cycles, float(ramp_cycles) >= 0, ">= 0")
        super().__init__(harmonics=int(harmonics), cycles=None if cycles is None else float(cycles),
                         ramp_cycles=float(ramp_cycles), min_frequency=float(min_frequency), **common)

    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        h, f_min = self.hyperparameters["harmonics"], self.hyperparameters["min_frequency"]
        oscillations = []
        for ep in episodes:
            sos = butter(4, f_min, btype="highpass", fs=1.0 / (ep.t[1] - ep.t[0]), output="sos")
            oscillations.append(sosfiltfilt(sos, ep.f, axis=0))
        dominant = int(np.argmax(np.var(np.vstack(oscillations), axis=0)))
        steady = []
        for ep, osc in zip(episodes, oscillations, strict=True):
            envelope = np.abs(hilbert(osc[:, dominant]))
            span = np.flatnonzero(envelope >= STEADY * envelope.max())
            lo, hi = span[0], span[-1] + 1
            steady.append((ep.t[lo:hi], ep.f[lo:hi], osc[lo:hi, dominant], ep.f[0]))
        # the high-passed signal finds the frequency; the fits use the raw signal with a trend, because the
        # filter, close to the oscillation's frequency, would also shrink its amplitude
        omegas = [estimate_frequency(t, f[:, dominant], h, f_min, osc) for t, f, osc, _ in steady]
        self.omega = float(np.mean(omegas))
        coeffs, offsets = [], []
        for t, f, _, start in steady:
            c = np.linalg.lstsq(_fit_design(t, self.omega, h), f, rcond=None)[0]  # (3 + 2h, Dm)
            cos, sin = c[TREND_TERMS:TREND_TERMS + h], c[TREND_TERMS + h:]
            # shift time so that the dominant feature's first harmonic is a pure sine (phase 0)
            shift = np.arctan2(cos[0, dominant], sin[0, dominant])
            k = np.arange(1, h + 1)[:, None]
            complex_c = (sin + 1j * cos) * np.exp(-1j * k * shift)
            coeffs.append(np.concatenate([complex_c.imag, complex_c.real]))
            # the oscillation's centre: the trend averaged over the span (odd terms vanish), from the start
            offsets.append(c[0] + c[2] * np.mean((t - t.mean()) ** 2) - start)
        self.coeffs, self.offset = np.mean(coeffs, axis=0), np.mean(offsets, axis=0)
        self.demo_cycles = float(np.mean([ep.t[-1] for ep in episodes]) * self.omega / (2 * np.pi))
        progress(1.0, f"rhythmic {self.omega / (2 * np.pi):.2f} Hz")

    @property
    def frequency(self) -> float:
        """Fundamental frequency in Hz."""
        return self.omega / (2 * np.pi)

    def generate(self, start=None, goal=None, duration=None, dt=0.01, span="motion"):
        """As `Learner.generate`; the goal defaults to the start (shaking in place)."""
        return super().generate(start, start if goal is None else goal, duration, dt, span)

    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        hp = self.hyperparameters
        period = 2 * np.pi / self.omega
        if duration is None:
            duration = (self.demo_cycles if hp["cycles"] is None else hp["cycles"]) * period
        t = np.linspace(0.0, duration, max(int(round(duration / dt)), 2) + 1)
        ramp = min(hp["ramp_cycles"] * period, duration / 2)
        envelope = min_jerk(t / ramp) * min_jerk((duration - t) / ramp)
        base = start.features + min_jerk(t / duration)[:, None] * (goal.features - start.features)
        oscillation = _design(t, self.omega, hp["harmonics"])[:, 1:] @ self.coeffs
        return t, base + envelope[:, None] * (self.offset + oscillation)

    def _state(self) -> dict[str, np.ndarray]:
        return {"omega": np.array(self.omega), "coeffs": self.coeffs, "offset": self.offset,
                "demo_cycles": np.array(self.demo_cycles)}

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.omega, self.demo_cycles = float(arrays["omega"]), float(arrays["demo_cycles"])
        self.coeffs, self.offset = arrays["coeffs"], arrays["offset"]
