"""A person's corrections (SKILL_correction_NNN.csv, kept by `run --corrections`) count in a skill's fit
`correction_weight` times (1 by default: as a demonstration); the model still names each file once (the
library's cache matches the folder)."""

from __future__ import annotations

import numpy as np
import pytest

from skills.demos import Demo, is_correction, weighted
from skills.dmp import DMP
from skills.errors import SkillError


def line(goal: float, name: str) -> Demo:
    t = np.linspace(0, 2, 201)
    return Demo.from_arrays(t, goal * (1 - np.cos(np.pi * t / 2)) / 2, source=f"/demos/pick/{name}")


DEMOS = [line(1.0, "pick_000.csv"), line(2.0, "pick_001.csv"), line(3.0, "pick_002.csv")]
CORRECTION = line(7.0, "pick_correction_000.csv")


def test_a_correction_counts_its_weight_the_demonstrations_once():
    assert [is_correction(d) for d in (*DEMOS, CORRECTION)] == [False, False, False, True]
    assert weighted([*DEMOS, CORRECTION]) == [*DEMOS, CORRECTION]
    assert [d.source for d in weighted([*DEMOS, CORRECTION], 3)].count(CORRECTION.source) == 3
    assert weighted(DEMOS, 3) == DEMOS


@pytest.mark.parametrize("weight, goal", [(3, (1 + 2 + 3 + 3 * 7) / 6), (1, (1 + 2 + 3 + 7) / 4)])
def test_the_fit_leans_on_the_correction_by_its_weight(weight, goal):
    model = DMP(correction_weight=weight).fit([*DEMOS, CORRECTION])
    assert model.generate().y[-1, 0] == pytest.approx(goal, abs=1e-3)   # to the demos' (weighted) mean goal
    assert model.demo_hashes == [d.sha256 for d in (*DEMOS, CORRECTION)]   # each file once


def test_a_weight_below_one_is_refused():
    with pytest.raises(SkillError, match="correction_weight must be an integer >= 1"):
        DMP(correction_weight=0)
    with pytest.raises(SkillError, match="correction_weight must be an integer >= 1"):
        DMP(correction_weight=2.5)
