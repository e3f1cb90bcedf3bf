"""Model files: one `.npz` holding the learner's arrays and a JSON metadata entry (`__meta__`) with the
format version, method, hyperparameters, demo hashes and sources, training time and library versions.
Written atomically (temporary file, then rename); read with allow_pickle=False."""

from __future__ import annotations

import json
import math
import platform
import zipfile
from pathlib import Path

import numpy as np
import scipy
import sklearn

from bt_runtime.util.fileio import atomic_open, open_regular

from .base import MAX_FIT_SAMPLES, non_finite_arrays
from .demos import GRIPPER_RANGE, MAX_REACH_M
from .errors import ModelError, SkillError
from .params import check_types, hyperparameters

FORMAT_VERSION = 2  # 2: the recorded time base (recorded_duration, idle_shares)
META_KEY = "__meta__"
COMMON_PREFIX = "common__"
MAX_MODEL_BYTES = 256 << 20  # the file, and its inflated arrays (the largest shipped are under 1 MB)
_KINDS = "biufcU"  # numbers and text: an object array would be a pickle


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
    _check_meta(meta, cls, str(path))
    try:
        model = cls(**meta["hyperparameters"])
        common = {k[len(COMMON_PREFIX):]: v for k, v in arrays.items() if k.startswith(COMMON_PREFIX)}
        model.load_common_state(common, meta["pose"], meta["dim"])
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
    _check_plausible(model, str(path))
    model.skill = meta.get("skill")
    return model


def _check_meta(meta: dict, cls, where: str) -> None:
    """The metadata's fields have their types (ModelError naming the field otherwise)."""
    fields = {"hyperparameters": dict, "pose": bool, "dim": int, "training_time": (int, float),
              "demo_hashes": list, "demo_sources": list}
    for name, kind in fields.items():
        if name not in meta:
            raise ModelError(f"{where}: incomplete {meta['method']} model: its metadata has no field {name}")
        if not isinstance(meta[name], kind) or (kind is int and isinstance(meta[name], bool)):
            raise ModelError(f"{where}: metadata field {name} is {meta[name]!r}, not of its type")
    if not all(isinstance(v, str) for v in meta["demo_hashes"] + meta["demo_sources"]):
        raise ModelError(f"{where}: metadata fields demo_hashes and demo_sources must be lists of strings")
    known = hyperparameters(cls)
    try:
        check_types(meta["method"], known, {k: v for k, v in meta["hyperparameters"].items() if k in known}, where)
    except SkillError as exc:
        raise ModelError(str(exc)) from None


def _check_plausible(model, where: str) -> None:
    """What a model asks of a motion is something training could have given: its dimension, its start,
    goal and gripper within the cell, its durations within what a demonstration may last."""
    goal, start = model.default_goal, model.default_start
    if model.pose:
        if model.dim != 8:
            raise ModelError(f"{where}: dim {model.dim} for a pose model, which has 8 (x y z qx qy qz qw gripper)")
        for name, endpoint in (("default_start", start), ("default_goal", goal)):
            reach = float(np.linalg.norm(endpoint.position))
            if reach > MAX_REACH_M:
                raise ModelError(f"{where}: {COMMON_PREFIX}{name} is {reach:.3g} m from the arm's base, more "
                                 f"than {MAX_REACH_M} m (the arm reaches about 0.7 m)")
        low, high = GRIPPER_RANGE
        if not np.all((model.gripper_profile >= low) & (model.gripper_profile <= high)):
            raise ModelError(f"{where}: {COMMON_PREFIX}gripper_profile leaves {low:g} .. {high:g}")
    elif not (model.dim == goal.features.size == start.features.size):
        raise ModelError(f"{where}: dim {model.dim} but a start of {start.features.size} and a goal of "
                         f"{goal.features.size} values")
    longest = MAX_FIT_SAMPLES * model.hyperparameters["fit_dt"]
    for name in ("mean_duration", "recorded_duration"):
        if not 0 < getattr(model, name) <= longest:
            raise ModelError(f"{where}: {COMMON_PREFIX}{name} {getattr(model, name):g} s is not in (0, {longest:g}] "
                             f"(at most {MAX_FIT_SAMPLES} samples of fit_dt)")
    shares = np.asarray(model.idle_shares, float)
    if shares.shape != (2,) or not np.all((shares >= 0) & (shares <= 1)) or shares.sum() >= 1:
        raise ModelError(f"{where}: {COMMON_PREFIX}idle_shares {shares.tolist()} are not two shares of a duration")


def _read(path) -> tuple[dict, dict[str, np.ndarray]]:
    path = Path(path)
    try:
        stream = open_regular(path, MAX_MODEL_BYTES)
    except FileNotFoundError:
        raise ModelError(f"{path}: no such model file") from None
    except IsADirectoryError:
        raise ModelError(f"{path}: is a folder, not a model file") from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        with stream, zipfile.ZipFile(stream) as archive:  # sizes from the directory, before anything is inflated
            entries = archive.infolist()
            inflated = sum(entry.file_size for entry in entries)
            if inflated > MAX_MODEL_BYTES:
                raise ModelError(f"{path}: its arrays would take {inflated / 2**20:.0f} MB, more than the "
                                 f"{MAX_MODEL_BYTES >> 20} MB a model may")
            arrays = {entry.filename.removesuffix(".npy"): _array(archive, entry) for entry in entries}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ModelError(f"{path}: not a model file (corrupt or not .npz: {exc})") from None
    if META_KEY not in arrays:
        raise ModelError(f"{path}: not a skills model file (no {META_KEY} entry)")
    try:
        meta = json.loads(str(arrays.pop(META_KEY)))
    except json.JSONDecodeError as exc:
        raise ModelError(f"{path}: corrupt metadata ({exc})") from None
    except RecursionError:
        raise ModelError(f"{path}: corrupt metadata (nesting too deep)") from None
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise ModelError(f"{path}: model format version {version!r}, this version reads {FORMAT_VERSION}; "
                         "retrain with `bt-runtime train`")
    if meta.get("method") not in _methods():
        raise ModelError(f"{path}: unknown method {meta.get('method')!r} (known: {', '.join(_methods())})")
    return meta, arrays


def _array(archive: zipfile.ZipFile, entry: zipfile.ZipInfo) -> np.ndarray:
    """One `.npy` member, whose header must describe exactly the data it holds (a header claiming more
    would have numpy allocate it all before reading); ValueError otherwise."""
    with archive.open(entry) as member:
        version = np.lib.format.read_magic(member)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"{entry.filename}: .npy format version {version}")
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read_header(member)
        if dtype.kind not in _KINDS:
            raise ValueError(f"{entry.filename}: arrays of {dtype} (objects, pickles) are not read")
        claimed, held = dtype.itemsize * math.prod(shape), entry.file_size - member.tell()
        if claimed != held:
            raise ValueError(f"{entry.filename}: its header claims shape {shape} of {dtype}, {claimed} bytes, "
                             f"and it holds {held}")
        data = np.frombuffer(bytearray(member.read(held)), dtype)
    return data.reshape(shape, order="F" if fortran else "C")
