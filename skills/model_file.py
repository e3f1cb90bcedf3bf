"""Model files: one `.npz` holding a learner's arrays and a JSON metadata entry (`__meta__`) with the
format version, method, hyperparameters, demo hashes and sources, training time and library versions.
Written atomically (temporary file, then rename); read bounded, with allow_pickle=False, as arrays and
metadata: `skills.model_io` makes a learner of them."""

from __future__ import annotations

import json
import math
import platform
import zipfile
from importlib.metadata import version
from pathlib import Path

import numpy as np
import scipy

from bt_runtime.util.fileio import atomic_open, open_regular

from .errors import ModelError

FORMAT_VERSION = 2  # 2: the recorded time base (recorded_duration, idle_shares)
META_KEY = "__meta__"
COMMON_PREFIX = "common__"
MAX_MODEL_BYTES = 256 << 20  # the file, and its inflated arrays (the largest shipped are under 1 MB)
_KINDS = "biufcU"  # numbers and text: an object array would be a pickle


def non_finite_arrays(arrays: dict[str, np.ndarray]) -> list[str]:
    """Names of the numeric arrays in `arrays` that hold a NaN or an infinity."""
    return [name for name, a in arrays.items()
            if np.asarray(a).dtype.kind in "fc" and not np.isfinite(np.asarray(a)).all()]


def save_model(model, path, skill: str | None = None) -> None:
    """Write a fitted learner to `path` (atomically)."""
    if not model.fitted:
        raise ModelError(f"{path}: cannot save an unfitted {model.method} model")
    meta = {"format_version": FORMAT_VERSION, "method": model.method, "skill": skill,
            "hyperparameters": model.hyperparameters, "pose": model.pose, "dim": model.dim,
            "demo_hashes": model.demo_hashes, "demo_sources": model.demo_sources,
            "training_time": model.training_time,
            "versions": {"python": platform.python_version(), "numpy": np.__version__,
                         "scipy": scipy.__version__, "scikit-learn": version("scikit-learn")}}  # read, not imported: a CLI start stays light
    arrays = {f"{COMMON_PREFIX}{k}": v for k, v in model.common_state().items()}
    arrays.update(model._state())
    arrays[META_KEY] = np.array(json.dumps(meta))
    with atomic_open(path, "wb") as f:
        np.savez(f, **arrays)


def read_model_file(path) -> tuple[dict, dict[str, np.ndarray]]:
    """(metadata, arrays) of a model file of this format version; ModelError naming the file otherwise."""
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
