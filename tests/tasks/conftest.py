"""Task tests train their models into a temporary folder (once per session), never into models/."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def _models_dir(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("BT_RUNTIME_MODELS", str(tmp_path_factory.mktemp("models")))
    yield
    mp.undo()
