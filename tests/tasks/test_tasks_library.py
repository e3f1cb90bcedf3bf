"""The skill library: trains once, reuses a valid cached model, retrains when the demos change."""

import shutil
from pathlib import Path

import pytest

from skills.errors import ModelError
from skills.library import SkillLibrary
from skills.model_io import read_metadata

DEMOS = Path(__file__).resolve().parents[2] / "data" / "demos"


@pytest.fixture
def library(tmp_path):
    demos = tmp_path / "demos"
    shutil.copytree(DEMOS / "pick", demos / "pick")
    return SkillLibrary(tmp_path / "models", demos)


def test_trains_once_and_then_reuses_the_file(library):
    model = library.model("pick", "dmp")
    path = library.path("pick", "dmp")
    stamp = path.stat().st_mtime_ns
    assert library.model("pick", "dmp") is model
    assert SkillLibrary(library.models_dir, library.demos_dir).model("pick", "dmp").fitted
    assert path.stat().st_mtime_ns == stamp          # not retrained
    assert read_metadata(path)["skill"] == "pick"
    assert not list(path.parent.glob(".*.tmp"))      # nothing half-written left


def test_retrains_when_the_demonstrations_change(library):
    library.model("pick", "dmp")
    before = read_metadata(library.path("pick", "dmp"))["demo_hashes"]
    (library.demos_dir / "pick" / "pick_000.csv").unlink()
    library.model("pick", "dmp")
    after = read_metadata(library.path("pick", "dmp"))["demo_hashes"]
    assert len(after) == len(before) - 1


def test_a_corrupt_model_file_is_retrained(library):
    path = library.path("pick", "dmp")
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a model")
    assert library.model("pick", "dmp").fitted
    assert read_metadata(path)["method"] == "dmp"


def test_no_model_and_no_demos_is_a_clear_error(library):
    with pytest.raises(ModelError, match="no model file .*pour_dmp.npz and no demonstrations"):
        library.model("pour", "dmp")
    with pytest.raises(ModelError, match="unknown method 'svm'"):
        library.model("pick", "svm")
