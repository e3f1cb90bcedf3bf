"""Model files: one `.npz` holding the learner's arrays and a JSON metadata entry (`__meta__`) with the
format version, method, hyperparameters, demo hashes and sources, training time and library versions.
Written atomically (temporary file, then rename); read with allow_pickle=False."""

from __future__ import annotations

import json
import platform
import zipfile
from pathlib import Path

import numpy as np
import scipy
import sklearn

from bt_runtime.fileio import atomic_open

from .base import non_finite_arrays
from .errors import ModelError, SkillError

FORMAT_VERSION = 2  # 2: the recorded time base (recorded_duration, idle_shares)
META_KEY = "__meta__"
COMMON_PREFIX = "common__"
MAX_MODEL_BYTES = 256 << 20  # inflated arrays of one model file (the largest shipped are under 1 MB)


def _methods() -> dict:
    from . import METHODS

    return METHODS


def save_model(model, path, skill: str | None = None) -> None:
    """Write a fitted learner to `path` (atomically)."""
    if not model.fitted:
        raise ModelError(f"{path}: cannot save an unfitted {model.method} model")
    meta = {"format_version": FORMAT_VERSION, "method": model.method, "skill": skill,
            "hyperparameters": model.hyperparameters, "pose": model.pose, "dim": model.dim,
            "demo_hashes": model.demo_hashes, "demo_sources": model.demo_sources,
            "training_time": model.training_time,
            "versions": {"python": platform.python_version(), "numpy": np.__version__,
                         "scipy": scipy.__version__, "scikit-learn": sklearn.__version__}}
    arrays = {f"{COMMON_PREFIX}{k}": v for k, v in model.common_state().items()}
    arrays.update(model._state())
    arrays[META_KEY] = np.array(json.dumps(meta))
    with atomic_open(path, "wb") as f:
        np.savez(f, **arrays)


def read_metadata(path) -> dict:
    """The JSON metadata of a model file."""
    return _read(path)[0]


def load_model(path):
    """A fitted learner from a model file written by `save`; ModelError names the file and the problem."""
    meta, arrays = _read(path)
    cls = _methods()[meta["method"]]
    try:
        model = cls(**meta["hyperparameters"])
        common = {k[len(COMMON_PREFIX):]: v for k, v in arrays.items() if k.startswith(COMMON_PREFIX)}
        model.load_common_state(common, bool(meta["pose"]), int(meta["dim"]))
        model._load_state(arrays)
        model.training_time = float(meta["training_time"])
        model.demo_hashes, model.demo_sources = list(meta["demo_hashes"]), list(meta["demo_sources"])
    except (KeyError, TypeError, ValueError, SkillError) as exc:  # SkillError: a hyperparameter out of range
        raise ModelError(f"{path}: incomplete or inconsistent {meta['method']} model ({exc!r})") from None
    missing = sorted(set(model.hyperparameters) - set(meta["hyperparameters"]))
    if missing:  # a hyperparameter added since: its default now may not be what the model was trained with
        raise ModelError(f"{path}: trained by an older version of {meta['method']} (no hyperparameter "
                         f"{', '.join(missing)}); train it again")
    bad = non_finite_arrays(arrays)
    if bad:
        raise ModelError(f"{path}: non-finite values in {', '.join(bad)}")
    model.skill = meta.get("skill")
    return model


def _read(path) -> tuple[dict, dict[str, np.ndarray]]:
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:  # sizes from the directory, before anything is inflated
            inflated = sum(entry.file_size for entry in archive.infolist())
        if inflated > MAX_MODEL_BYTES:
            raise ModelError(f"{path}: its arrays would take {inflated / 2**20:.0f} MB, more than the "
                             f"{MAX_MODEL_BYTES >> 20} MB a model may")
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ModelError(f"{path}: no such model file") from None
    except IsADirectoryError:
        raise ModelError(f"{path}: is a folder, not a model file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ModelError(f"{path}: not a model file (corrupt or not .npz: {exc})") from None
    if META_KEY not in arrays:
        raise ModelError(f"{path}: not a skills model file (no {META_KEY} entry)")
    try:
        meta = json.loads(str(arrays.pop(META_KEY)))
    except json.JSONDecodeError as exc:
        raise ModelError(f"{path}: corrupt metadata ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise ModelError(f"{path}: model format version {version!r}, this version reads {FORMAT_VERSION}; "
                         "retrain with `bt-runtime train`")
    if meta.get("method") not in _methods():
        raise ModelError(f"{path}: unknown method {meta.get('method')!r} (known: {', '.join(_methods())})")
    return meta, arrays
