"""Hand-eye extrinsics (config/hand_eye.yaml) and the camera pose they give at capture time."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.tree import yamlsource
from bt_runtime.util.errors import UserError

from .frames import make_T

DEFAULT_HAND_EYE = Path(__file__).parent / "config" / "hand_eye.yaml"
MAX_OFFSET_M = 10.0  # a camera further than this from its parent frame is a typo, not a cell


@dataclass(frozen=True)
class Extrinsics:
    """T_<parent>_cam of one camera: `parent` is "tcp" (moves with the arm) or "base" (fixed)."""

    camera: str
    parent: str
    T_parent_cam: np.ndarray

    def camera_pose_fn(self, T_base_parent_fn: Callable[[], np.ndarray] | None = None) -> Callable[[], np.ndarray]:
        """A function giving T_base_cam = T_base_<parent> @ T_<parent>_cam, read when it is called."""
        if self.parent == "base":
            return lambda: self.T_parent_cam.copy()
        if T_base_parent_fn is None:
            raise UserError(f"camera '{self.camera}' rides on the {self.parent}: its pose needs T_base_{self.parent}")
        return lambda: np.asarray(T_base_parent_fn(), dtype=float) @ self.T_parent_cam


def load_hand_eye(path: str | Path | None = None) -> dict[str, Extrinsics]:
    """Extrinsics per camera name from a hand-eye file (the project's when `path` is None)."""
    path = Path(path) if path is not None else DEFAULT_HAND_EYE
    doc, _, problems = yamlsource.load(path)
    if problems:
        raise UserError(f"hand-eye file {problems[0]}")
    if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), dict):
        raise UserError(f"{path}: expected a 'cameras' mapping")
    out = {}
    for name, entry in doc["cameras"].items():
        where = f"{path}: cameras.{name}"
        try:
            parent = entry["parent"]
            t = np.asarray(entry["translation"], dtype=float).reshape(3)
            q = np.asarray(entry.get("quaternion", [0, 0, 0, 1]), dtype=float).reshape(4)
        except (TypeError, KeyError, ValueError) as exc:
            raise UserError(f"{where}: needs parent, translation [x, y, z] and quaternion [x, y, z, w] ({exc})") from None
        if not (np.all(np.isfinite(t)) and np.all(np.abs(t) <= MAX_OFFSET_M)):
            raise UserError(f"{where}.translation: must be finite and within {MAX_OFFSET_M:g} m, got {t.tolist()}")
        if parent not in ("tcp", "base"):
            raise UserError(f"{where}.parent: must be 'tcp' or 'base', got {parent!r}")
        if not np.isclose(np.linalg.norm(q), 1.0, atol=1e-3):
            raise UserError(f"{where}.quaternion: not a unit quaternion: {q.tolist()}")
        out[str(name)] = Extrinsics(str(name), parent, make_T(t, Rotation.from_quat(q)))
    return out
