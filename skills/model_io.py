"""A fitted learner from a model file (`skills.model_file`): its metadata checked against the method's
hyperparameters, its arrays against what training could have given."""

from __future__ import annotations

import numpy as np

from .base import MAX_FIT_SAMPLES
from .demos import GRIPPER_RANGE, MAX_REACH_M
from .errors import ModelError, SkillError
from .model_file import COMMON_PREFIX, non_finite_arrays, read_model_file
from .params import check_types, hyperparameters


def _methods() -> dict:
    from . import METHODS  # every learner: this module sits above them (and none of them imports it)

    return METHODS


def read_metadata(path) -> dict:
    """The JSON metadata of a model file."""
    return _read(path)[0]


def load_model(path):
    """A fitted learner from a model file written by `Learner.save`; ModelError names the file and the problem."""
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
    fields: dict[str, type | tuple[type, ...]] = {
        "hyperparameters": dict, "pose": bool, "dim": int, "training_time": (int, float),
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
    meta, arrays = read_model_file(path)
    if meta.get("method") not in _methods():
        raise ModelError(f"{path}: unknown method {meta.get('method')!r} (known: {', '.join(_methods())})")
    return meta, arrays
