"""What a demonstration, an option or a model file asks of training and loading is bounded before any
work starts (red-team B9, B12, B22): a time column in microseconds, `--fit-dt 1e-7`, `--n-basis 1e8` and
a zip bomb of a model file each get one clear error instead of gigabytes."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from skills import model_file
from skills.base import MAX_FIT_SAMPLES
from skills.demos import Demo
from skills.dmp import DMP, MAX_BASIS
from skills.errors import ModelError, SkillError
from skills.model_file import MAX_MODEL_BYTES
from skills.model_io import load_model


def demo(scale: float = 1.0) -> Demo:
    """A 1-D reach of 2 s, its last 0.1 s slow enough to pass for idle once it lasts 0.5 s (times multiplied by
    `scale`: 1e6 is a column in microseconds, which trims it to 1.9e6 s)."""
    t = np.linspace(0.0, 2.0, 201)
    return Demo(t * scale, (np.sin(np.pi * t / 4.0) ** 2)[:, None], source=f"reach_x{scale:g}.csv")


def test_a_demo_that_would_resample_to_too_many_samples_is_refused():
    with pytest.raises(SkillError, match=r"reach_x1e\+06.csv lasts 1.9e\+06 s: at fit_dt 0.01 s that is 1.9e\+08 "
                                         rf"samples, more than {MAX_FIT_SAMPLES} \(is its time column in seconds\?\)"):
        DMP().fit([demo(1e6)])
    with pytest.raises(SkillError, match=r"at fit_dt 1e-07 s that is 2e\+07 samples"):
        DMP(fit_dt=1e-7).fit([demo()])
    assert DMP().fit([demo(1e3)]).fitted  # milliseconds taken for seconds: long, but within the bound


def test_n_basis_is_bounded():
    with pytest.raises(SkillError, match=f"dmp: n_basis must be 2 to {MAX_BASIS}, got 100000000"):
        DMP(n_basis=100_000_000)
    assert DMP(n_basis=MAX_BASIS).hyperparameters["n_basis"] == MAX_BASIS


def test_a_model_file_whose_arrays_inflate_past_the_limit_is_refused_unread(tmp_path, monkeypatch):
    assert MAX_MODEL_BYTES == 256 << 20
    monkeypatch.setattr(model_file, "MAX_MODEL_BYTES", 8 << 20)  # the same check, on a bomb that is quick to make
    path = tmp_path / "bomb_dmp.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:  # 10 MB of zeros in about 10 KB
        with archive.open("weights.npy", "w") as entry:
            entry.write(bytes(10 << 20))
    assert path.stat().st_size < 100_000
    with pytest.raises(ModelError, match=r"bomb_dmp.npz: its arrays would take 10 MB, more than the 8 MB a model may"):
        load_model(path)
