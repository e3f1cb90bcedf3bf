"""Hostile demonstrations, model files and skill names (the red-team sweep's B8, B19, B20, B21, A22)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from synth import reaches

import skills
from skills import Demo, SkillError
from skills.library import SkillLibrary


def _rewrite(path, out, meta_change=None, **arrays):
    data = dict(np.load(path))
    meta = json.loads(str(data["__meta__"]))
    if meta_change:
        meta_change(meta)
    data.update(arrays, __meta__=np.array(json.dumps(meta)))
    np.savez(out, **data)
    return out


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp("models") / "good.npz"
    skills.DMP().fit(reaches(2)).save(path)
    return path


def test_one_huge_demo_value_is_refused_not_trained_into_nan():
    demos = reaches(2)
    y = demos[0].y.copy()
    y[50, 0] = 1e308  # finite, so the CSV check passes; its velocity overflows (a generic demo has no bounds)
    poisoned = Demo.from_arrays(demos[0].t, y, source="d.csv")
    with pytest.raises(SkillError, match="non-finite .*d.csv"):
        skills.DMP().fit([poisoned, Demo.from_arrays(demos[1].t, demos[1].y)])


def test_a_model_asking_for_a_billion_basis_functions_is_refused_at_load(good, tmp_path):
    huge = _rewrite(good, tmp_path / "huge.npz", lambda m: m["hyperparameters"].update(n_basis=10**9))
    with pytest.raises(skills.ModelError, match="inconsistent dmp model .*n_basis must be 2 to 2000, got 1000000000"):
        skills.load_model(huge)


def test_nan_weights_are_refused_at_load(good, tmp_path):
    weights = np.load(good)["weights"].copy()
    weights[0, 0] = np.nan
    with pytest.raises(skills.ModelError, match="non-finite values in weights"):
        skills.load_model(_rewrite(good, tmp_path / "nan.npz", weights=weights))


def test_missing_training_time_is_a_model_error(good, tmp_path):
    path = _rewrite(good, tmp_path / "old.npz", lambda m: m.pop("training_time"))
    with pytest.raises(skills.ModelError, match="incomplete dmp model: its metadata has no field training_time"):
        skills.load_model(path)


@pytest.mark.parametrize("name", ["/tmp/x", "../x", "B/travdemos/x", ".hidden", ""])
def test_skill_names_cannot_leave_the_models_folder(tmp_path, name):
    library = SkillLibrary(tmp_path / "models", tmp_path / "demos")
    with pytest.raises(skills.ModelError, match="not a plain name"):
        library.model(name, "dmp")
    assert library.path("pick", "dmp") == tmp_path / "models" / "pick_dmp.npz"


def test_a_column_named_twice_is_refused(tmp_path):
    """B4: the first of two `x` columns was used silently."""
    path = tmp_path / "d.csv"
    rows = "".join(f"{i * 0.1},0.3,0,0.2,1,0,0,0,850,0.9\n" for i in range(6))
    path.write_text("t,x,y,z,qx,qy,qz,qw,gripper,x\n" + rows)
    with pytest.raises(skills.DemoError, match="d.csv:1: column\\(s\\) x appear more than once"):
        skills.load_demos(path)
