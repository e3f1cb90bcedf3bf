"""Rhythmic skills (SHAKE): a Fourier movement primitive.

Learned from the demos: the fundamental frequency (FFT peak, above `min_frequency`, of the feature that
oscillates most, refined by least squares), each feature's amplitude and phase per harmonic (least squares
over the part of each demo where it oscillates at least half as much as at its peak, phases aligned across
demos on the first harmonic of that feature) and the oscillation's centre offset from the start. Motion
slower than `min_frequency` (reaching the shaking pose, lifting the glass) is filtered out first
(zero-phase Butterworth high-pass), so it neither hides the frequency nor biases the fit. Generated:

    y(t) = base(t) + centre(t) * offset + envelope(t) * (sum_h a_h cos(h w t) + b_h sin(h w t))

where base moves from start to goal with a minimum-jerk profile (goal defaults to the start: shaking in
place), the envelope rises and falls with minimum-jerk ramps of `ramp_cycles` periods, so position,
velocity and acceleration start and end smoothly, and centre takes the motion to the oscillation's
centre and back with minimum-jerk ramps as long as the demos took to get there and back (their mean
time before and after the steady oscillation): over one period, the SHAKE's 7 cm lift ran at 0.3 m/s and
2.4 m/s^2, and the driver's limits then slowed the whole shake, frequency and all, by a quarter. The number of cycles is a hyperparameter (`cycles`,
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
# what `phase_aligned_mean` takes for an oscillation: cycles over the steady span, the share of the
# high-passed signal's variance there that one sinusoid explains, its amplitude over the feature's range
OSCILLATING_CYCLES, OSCILLATING_FIT, OSCILLATING_AMPLITUDE = 1.5, 0.9, 0.1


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
    oscillates along (the principal axis of the windowed spectrum's peak component, so that a quick
    non-periodic move left by the filter does not tilt it), and over the span where its envelope is at
    least STEADY of its peak, the frequency (`estimate_frequency`) and the first harmonic's amplitude
    (least squares beside a trend, so the filter does not shrink it)."""
    sos = butter(4, min_frequency, btype="highpass", fs=1.0 / (t[1] - t[0]), output="sos")
    osc = sosfiltfilt(sos, y, axis=0)
    n = 8 * len(t)
    spectrum = np.fft.rfft((osc - osc.mean(axis=0)) * np.hanning(len(t))[:, None], n, axis=0)
    band = np.flatnonzero(np.fft.rfftfreq(n, t[1] - t[0]) >= min_frequency)
    peak = spectrum[band[np.argmax(np.sum(np.abs(spectrum[band]) ** 2, axis=1))]]
    axis = np.linalg.svd(np.vstack([peak.real, peak.imag]), full_matrices=False)[2][0]
    along, raw = osc @ axis, y @ axis
    envelope = np.abs(hilbert(along))
    span = np.flatnonzero(envelope >= STEADY * envelope.max())
    ts, lo, hi = t[span[0]:span[-1] + 1], span[0], span[-1] + 1
    omega = estimate_frequency(ts, raw[lo:hi], 1, min_frequency, along[lo:hi])
    c = np.linalg.lstsq(_fit_design(ts, omega, 1), raw[lo:hi], rcond=None)[0]
    return omega / (2 * np.pi), float(np.hypot(c[TREND_TERMS], c[TREND_TERMS + 1]))


def steady_oscillations(episodes: list[Episode], min_frequency: float):
    """The feature that oscillates most over all `episodes` once motion slower than `min_frequency` (Hz) is
    filtered out (zero-phase Butterworth high-pass), and per episode (lo, hi, that feature high-passed):
    samples lo:hi are where its envelope is at least STEADY of its peak."""
    oscillations = []
    for ep in episodes:
        sos = butter(4, min_frequency, btype="highpass", fs=1.0 / (ep.t[1] - ep.t[0]), output="sos")
        oscillations.append(sosfiltfilt(sos, ep.f, axis=0))
    dominant = int(np.argmax(np.var(np.vstack(oscillations), axis=0)))
    spans = []
    for osc in oscillations:
        envelope = np.abs(hilbert(osc[:, dominant]))
        span = np.flatnonzero(envelope >= STEADY * envelope.max())
        if not span.size:  # non-finite after filtering (a demo value near the float limit)
            raise SkillError("rhythmic: the demonstration's oscillation is not finite")
        spans.append((span[0], span[-1] + 1, osc[:, dominant]))
    return dominant, spans


def phase_aligned_mean(episodes: list[Episode], min_frequency: float = 1.5) -> Episode | None:
    """The mean of the demos time-warped so that their oscillations are in phase, or None unless every
    demo oscillates: over its steady span (`steady_oscillations`) at least OSCILLATING_CYCLES cycles of
    a first harmonic that explains OSCILLATING_FIT of the high-passed feature, OSCILLATING_AMPLITUDE
    of that feature's range or more (the SHAKE demos: 1.9 cycles, 0.99, 0.26; the discrete demos of
    data/demos fail at least one).

    Each demo's time is mapped linearly onto a common clock: scaled by its frequency over the reference
    one (the demos' cycles over their time) and shifted by a phase, the whole cycles of which put its
    steady span's middle nearest the demos' mean middle. The clock runs from the demos' mean mapped start
    to their mean mapped end (as long as their mean duration); a demo is held at its first or last
    sample outside its own span. Averaged unaligned, demos shaking at 2.1 to 2.6 Hz cancel: the DMP
    learned on data/demos/shake shook 3.3 mm for their 4.9 to 6.6."""
    try:
        dominant, spans = steady_oscillations(episodes, min_frequency)
    except SkillError:
        return None
    if any(osc[lo:hi].std() * np.sqrt(2) < OSCILLATING_AMPLITUDE * np.ptp(ep.f[:, dominant])
           for ep, (lo, hi, osc) in zip(episodes, spans, strict=True)):
        return None  # cheap first: no discrete motion of data/demos comes near
    omegas, phases, middles = [], [], []
    for ep, (lo, hi, osc) in zip(episodes, spans, strict=True):
        t = ep.t[lo:hi]
        try:
            omega = estimate_frequency(t, ep.f[lo:hi, dominant], 1, min_frequency, osc[lo:hi])
        except SkillError:
            return None
        harmonic = _design(t, omega, 1)
        fitted = harmonic @ np.linalg.lstsq(harmonic, osc[lo:hi], rcond=None)[0]
        explained = 1.0 - np.var(osc[lo:hi] - fitted) / np.var(osc[lo:hi])
        if (t[-1] - t[0]) * omega / (2 * np.pi) < OSCILLATING_CYCLES or explained < OSCILLATING_FIT:
            return None
        c = np.linalg.lstsq(_fit_design(t, omega, 1), ep.f[lo:hi, dominant], rcond=None)[0]
        omegas.append(omega)
        phases.append(np.arctan2(c[TREND_TERMS], c[TREND_TERMS + 1]))  # a cos + b sin = A sin(w t + phase)
        middles.append(t.mean())
    omegas, phases, middles = np.array(omegas), np.array(phases), np.array(middles)
    durations = np.array([ep.t[-1] for ep in episodes])
    omega = float(np.sum(omegas * durations) / durations.sum())
    # clock time u of demo time t: omega u = omega_i t + phase_i - 2 pi k_i
    turns = np.round((omegas * middles + phases - omega * middles.mean()) / (2 * np.pi))
    offsets = phases - 2 * np.pi * turns
    begin, end = np.mean(offsets / omega), np.mean((omegas * durations + offsets) / omega)
    dt = float(np.mean([ep.t[1] - ep.t[0] for ep in episodes]))
    u = np.linspace(begin, end, max(int(round((end - begin) / dt)), 4) + 1)
    warped = []
    for ep, omega_i, offset in zip(episodes, omegas, offsets, strict=True):
        t = np.clip((omega * u - offset) / omega_i, 0.0, ep.t[-1])
        warped.append(np.stack([np.interp(t, ep.t, col) for col in ep.f.T], axis=1))
    f = np.mean(warped, axis=0)
    return Episode(u - begin, f, Endpoint(f[0]), Endpoint(f[-1]))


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
        dominant, spans = steady_oscillations(episodes, f_min)
        steady = [(ep.t[lo:hi], ep.f[lo:hi], osc[lo:hi], ep.f[0])
                  for ep, (lo, hi, osc) in zip(episodes, spans, strict=True)]
        # the high-passed signal finds the frequency; the fits use the raw signal with a trend, because the
        # filter, close to the oscillation's frequency, would also shrink its amplitude
        omegas = [estimate_frequency(t, f[:, dominant], h, f_min, osc) for t, f, osc, _ in steady]
        self.omega = float(np.mean(omegas))
        coeffs, offsets = [], []
        self.lead = np.mean([(ep.t[lo] - ep.t[0], ep.t[-1] - ep.t[hi - 1])
                             for ep, (lo, hi, _) in zip(episodes, spans, strict=True)], axis=0)
        # each demo at its own frequency: at the mean one, a demo 10 % faster drifts out of phase over its
        # steady span and its fitted amplitude shrinks (the SHAKE demos' first harmonic: 5.34 mm for 5.70)
        for (t, f, _, start), omega in zip(steady, omegas, strict=True):
            c = np.linalg.lstsq(_fit_design(t, omega, h), f, rcond=None)[0]  # (3 + 2h, Dm)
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
        lead_in, lead_out = (max(min(lead, duration / 2), ramp) for lead in self.lead)
        centre = min_jerk(t / lead_in) * min_jerk((duration - t) / lead_out)
        base = start.features + min_jerk(t / duration)[:, None] * (goal.features - start.features)
        oscillation = _design(t, self.omega, hp["harmonics"])[:, 1:] @ self.coeffs
        return t, base + centre[:, None] * self.offset + envelope[:, None] * oscillation

    def _state(self) -> dict[str, np.ndarray]:
        return {"omega": np.array(self.omega), "coeffs": self.coeffs, "offset": self.offset,
                "demo_cycles": np.array(self.demo_cycles), "lead": self.lead}

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.omega, self.demo_cycles = float(arrays["omega"]), float(arrays["demo_cycles"])
        self.coeffs, self.offset, self.lead = arrays["coeffs"], arrays["offset"], arrays["lead"]
