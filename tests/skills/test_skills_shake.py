"""The learned SHAKE keeps the demonstrated amplitude and frequency (docs/tasks.md: the shake's methods are
dmp, the default, and rhythmic; replay is the recording itself)."""

from pathlib import Path

import numpy as np
import pytest
from synth import shake

import skills
from skills.preprocess import resample
from skills.rhythmic import measure_oscillation, phase_aligned_mean

DEMOS = Path(__file__).parents[2] / "data" / "demos"


@pytest.fixture(scope="module")
def shakes():
    return skills.load_demos(DEMOS / "shake")


def demo_oscillations(demos):
    """(f, A) of each demo, resampled at 10 ms as the learners see it."""
    return np.array([measure_oscillation(r.t, r.y[:, :3]) for r in (resample(d, 0.01) for d in demos)])


@pytest.mark.parametrize("method", ["dmp", "rhythmic"])
def test_learned_shake_keeps_amplitude_and_frequency_within_10_percent(shakes, method):
    """Every demo shakes at 2.06 to 2.59 Hz, 4.9 to 6.6 mm; learned from all 8 (before: the DMP shook 3.2 mm,
    the rhythmic learner 4.8 mm for their mean 5.7 mm)."""
    f_demos, a_demos = demo_oscillations(shakes).mean(axis=0)
    traj = skills.METHODS[method]().fit(shakes).generate()
    f, a = measure_oscillation(traj.t, traj.position)
    assert f == pytest.approx(f_demos, rel=0.1) and a == pytest.approx(a_demos, rel=0.1)


def test_out_of_phase_shakes_average_to_their_amplitude():
    """Shakes of 6 and 4 cm at 2.0 and 2.4 Hz over 4 and 4.5 s: on the DMP's phase (time over duration) they
    drift in and out of phase, and fitted as they are they cancel; phase-aligned, the DMP keeps their mean
    amplitude and frequency."""
    demos = [shake(duration=4.0, freq=2.0, amp=0.06), shake(duration=4.5, freq=2.4, amp=0.04, seed=1)]
    f_demos, a_demos = demo_oscillations(demos).mean(axis=0)
    traj = skills.DMP().fit(demos).generate()
    f, a = measure_oscillation(traj.t, traj.position)
    assert f == pytest.approx(f_demos, rel=0.1) and a == pytest.approx(a_demos, rel=0.1)


@pytest.mark.parametrize("skill", ["pick", "pick_side", "place", "pour"])
def test_discrete_demos_are_not_phase_aligned(skill):
    """The DMP of a discrete skill is fitted on its demos as they are (their tremor is no oscillation)."""
    demos = skills.load_demos(DEMOS / skill)
    model = skills.DMP()
    model.pose, model.dim = True, demos[0].dim
    assert phase_aligned_mean([model._episode(resample(d, 0.01)) for d in demos]) is None
