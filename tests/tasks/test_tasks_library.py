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


def test_a_skills_own_hyperparameters_train_its_models_and_a_change_retrains(library):
    folder = library.demos_dir / "pick"
    (folder / "hyperparameters.yaml").write_text("dmp: {n_basis: 12}\ngmm: {n_components: 3}\n")
    model = library.model("pick", "dmp")
    assert model.hyperparameters["n_basis"] == 12
    assert read_metadata(library.path("pick", "dmp"))["hyperparameters"]["n_basis"] == 12
    (folder / "hyperparameters.yaml").write_text("dmp: {n_basis: 15}\n")
    assert library.model("pick", "dmp").hyperparameters["n_basis"] == 15   # trained again
    (folder / "hyperparameters.yaml").unlink()
    assert library.model("pick", "dmp").hyperparameters["n_basis"] != 15   # the defaults again


@pytest.mark.parametrize("text,message", [
    ("dmp: [1, 2]\n", "expected a mapping of method to {hyperparameter: value}"),
    ("dpm: {n_basis: 12}\n", "unknown method 'dpm'"),
    ("dmp: {n_basis: 12, alfa: 3}\n", "'alfa' is not a hyperparameter of dmp"),
    ("dmp: {n_basis: [\n", "YAML syntax error"),
    ("dmp: {n_basis: '12'}\n", "dmp n_basis must be an integer, got '12'"),
    ("bc: {frame: sideways}\n", "bc: frame must be 'heading' or 'world', got 'sideways'"),
])
def test_a_malformed_skill_hyperparameters_file_is_one_message_naming_it(library, text, message):
    from skills.errors import SkillError

    path = library.demos_dir / "pick" / "hyperparameters.yaml"
    path.write_text(text)
    with pytest.raises(SkillError, match=message) as err:
        library.model("pick", "dmp")
    assert str(err.value).startswith(str(path))
    assert not library.path("pick", "dmp").exists()   # nothing trained


def test_the_pour_is_learned_by_bc_in_the_world_frame_on_the_demos_line():
    """data/demos/pour/hyperparameters.yaml: in the heading frame BC's pour spilled a drop (prepare_mixture,
    level 0, seed 3003), and on the minimum-jerk line another (level 1, seed 3003); the side picks keep
    the defaults (the heading frame, which their demos need)."""
    from skills import METHODS
    from skills.params import skill_hyperparameters

    assert skill_hyperparameters(DEMOS / "pour", METHODS)["bc"] == {"frame": "world", "line": "demos"}
    assert skill_hyperparameters(DEMOS / "pick_side", METHODS)["bc"] == {}
    defaults = METHODS["bc"]().hyperparameters
    assert defaults["frame"] == "heading" and defaults["line"] == "min_jerk"
