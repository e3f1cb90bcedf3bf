"""The model library (service "skills", entry point `skills` of the group bt_runtime.services).

`library.model(skill, method)` returns a fitted learner: the model file `<models>/<skill>_<method>.npz`
when it is valid and was trained on exactly the demonstrations now in `<demos>/<skill>` (same SHA-256
hashes, same order), otherwise a model trained from those demonstrations once and saved there
(atomically, so a crash never leaves half a file). A model file without demonstrations beside it is
used as it is. Loaded models are shared within the process, keyed by file and modification time, so
an evaluation of many trials loads each once. A skill's demos folder may hold `hyperparameters.yaml`
(per method, skills/params.py): its models are trained with those, and a model trained otherwise is
trained again.

Folders: options `models_dir` / `demos_dir`, else the environment's `BT_RUNTIME_MODELS` /
`BT_RUNTIME_DEMOS`, else `models/` and `data/demos/` of the current folder when it has `data/demos`,
else of the project's checkout.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from bt_runtime.core.backend import service_provider

from .demos import load_demos, read_demo_bytes
from .errors import ModelError
from .model_io import load_model, read_metadata
from .params import skill_hyperparameters

log = logging.getLogger(__name__)
PROJECT_ROOT = Path(__file__).resolve().parent.parent
_SKILL_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_LOADED: dict[tuple[str, int, int], Any] = {}


def _root() -> Path:
    return Path.cwd() if (Path.cwd() / "data" / "demos").is_dir() else PROJECT_ROOT


def _checked_name(skill: str) -> str:
    """A skill name is one file-name part, so that its model stays in the models folder and its
    demonstrations in the demos folder (a name like "/tmp/x" or "../x" would leave them)."""
    if not isinstance(skill, str) or not _SKILL_NAME.fullmatch(skill):
        raise ModelError(f"skill name {skill!r} is not a plain name (letters, digits, '_', '-', '.'; no folders)")
    return skill


class SkillLibrary:
    """Finds, trains and caches skill models; see the module docstring."""

    def __init__(self, models_dir: str | Path | None = None, demos_dir: str | Path | None = None):
        self.models_dir = Path(models_dir) if models_dir else _root() / "models"
        self.demos_dir = Path(demos_dir) if demos_dir else _root() / "data" / "demos"

    def path(self, skill: str, method: str) -> Path:
        return self.models_dir / f"{_checked_name(skill)}_{method}.npz"

    def demo_files(self, skill: str) -> list[Path]:
        folder = self.demos_dir / _checked_name(skill)
        return sorted(folder.glob("*.csv")) if folder.is_dir() else []

    def model(self, skill: str, method: str):
        """The fitted learner of `skill` by `method` (SkillError/ModelError when there is none to be had)."""
        from . import METHODS

        if method not in METHODS:
            raise ModelError(f"unknown method '{method}' for skill '{skill}' (known: {', '.join(METHODS)})")
        path, demos = self.path(skill, method), self.demo_files(skill)
        # the learner as it is now, with the skill's own hyperparameters (its hyperparameters.yaml)
        learner = METHODS[method](**skill_hyperparameters(self.demos_dir / skill, {method: METHODS[method]})[method])
        if path.is_file() and self._up_to_date(path, skill, method, demos, learner.hyperparameters):
            return self._load(path)
        if not demos:
            raise ModelError(f"skill '{skill}': no model file {path} and no demonstrations in "
                             f"{self.demos_dir / skill} to train one from")
        log.warning("training %s with %s from %d demonstrations in %s", skill, method, len(demos),
                    self.demos_dir / skill)
        model = learner.fit(load_demos(self.demos_dir / skill))
        model.save(path, skill=skill)
        return self._load(path)

    def oscillation(self, skill: str) -> tuple[float, float]:
        """The mean frequency (Hz) and amplitude (m) of the demonstrations of a rhythmic `skill`'s TCP
        position (`measure_oscillation` of each); SkillError when it has none."""
        from .rhythmic import measure_oscillation

        folder = self.demos_dir / _checked_name(skill)
        if not self.demo_files(skill):
            raise ModelError(f"skill '{skill}': no demonstrations in {folder} to compare a motion with")
        measured = [measure_oscillation(d.t, d.y[:, :3]) for d in load_demos(folder)]
        return float(np.mean([f for f, _ in measured])), float(np.mean([a for _, a in measured]))

    @staticmethod
    def measure_oscillation(t, y) -> tuple[float, float]:
        """`skills.rhythmic.measure_oscillation`: (Hz, amplitude) of a uniformly sampled motion y (N, D)."""
        from .rhythmic import measure_oscillation

        return measure_oscillation(t, y)

    @staticmethod
    def _up_to_date(path: Path, skill: str, method: str, demos: list[Path], hyperparameters: dict) -> bool:
        try:
            meta = read_metadata(path)
        except ModelError as exc:
            if not demos:
                raise
            log.warning("%s; retraining", exc)
            return False
        if meta.get("method") != method or meta.get("skill") not in (None, skill):
            return False
        if not demos:
            return True
        # trained with `hyperparameters`: a changed default (or a new hyperparameter, or a changed
        # hyperparameters.yaml) retrains
        return (meta.get("hyperparameters") == json.loads(json.dumps(hyperparameters))
                and meta.get("demo_hashes") == [hashlib.sha256(read_demo_bytes(f)).hexdigest() for f in demos])

    @staticmethod
    def _load(path: Path):
        stat = path.stat()
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
        if key not in _LOADED:
            _LOADED[key] = load_model(path)
        return _LOADED[key]


@service_provider(provides=("skills",))
def provide(backend, options: dict[str, Any]) -> None:
    """Add the "skills" service (a SkillLibrary) to any backend."""
    backend.services.setdefault("skills", SkillLibrary(
        options.get("models_dir") or os.environ.get("BT_RUNTIME_MODELS"),
        options.get("demos_dir") or os.environ.get("BT_RUNTIME_DEMOS")))
