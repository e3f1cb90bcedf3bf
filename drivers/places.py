"""The cell's named places (service "places"): where a tree's `{place: NAME}` poses come from.

The simulated cell names its places in its scene: every site of the world body (`human`, the person's
handover spot). A real cell has no scene file: its places are written in a YAML file given with `--places
FILE` (`places: {NAME: pose}`, each pose as in a tree's `poses:` section), which also adds to, or moves,
the simulated cell's places.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bt_runtime.core.backend import Backend, service_provider, settings
from bt_runtime.core.context import declare_service
from bt_runtime.core.poses import NAME, Places, canonical, pose_problem
from bt_runtime.tree import yamlsource
from bt_runtime.util.errors import UserError

declare_service("places", "the cell's named places: the simulated cell's scene sites, or --places FILE", Places)


class CellPlaces:
    """Named poses `{position, orientation}` (base frame, orientation xyzw)."""

    def __init__(self, places: dict[str, dict[str, Any]]):
        self._places = dict(places)

    def place(self, name: str) -> dict[str, Any] | None:
        return self._places.get(name)

    def names(self) -> list[str]:
        return sorted(self._places)

    def with_places(self, more: CellPlaces) -> CellPlaces:
        """These places with `more`'s added (a name in both: `more`'s pose)."""
        return CellPlaces({**self._places, **more._places})


def scene_places(model, data) -> CellPlaces:
    """The places of a MuJoCo scene: its world body's sites, at their poses in `data` (the base frame is
    the world frame of the simulated cell)."""
    import mujoco

    places = {}
    for i in range(model.nsite):
        if model.site_bodyid[i] != 0:
            continue
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[i])   # w, x, y, z
        places[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i)] = {
            "position": [round(float(v), 6) for v in data.site_xpos[i]],
            "orientation": [round(float(v), 9) for v in (*quat[1:], quat[0])]}
    return CellPlaces(places)


def read_places(path: str | Path) -> CellPlaces:
    """The places of a file `places: {NAME: pose}`; a UserError naming the file, line and place otherwise."""
    data, marks, problems = yamlsource.load(path)
    if problems:
        raise UserError(f"places file {problems[0]}")
    if not isinstance(data, dict) or set(data) != {"places"} or not isinstance(data["places"], dict):
        raise UserError(f"{marks.of(data)}: a places file is a mapping with one key, places: {{NAME: pose}}")
    raw, places = data["places"], {}
    for name, written in raw.items():
        if not isinstance(name, str) or not NAME.match(name):
            raise UserError(f"{marks.key(raw, name)}: place name {name!r} must be a word (letters, digits, _ and -)")
        problem = pose_problem(written, names=False) if isinstance(written, dict) else \
            "must be a mapping {position, rpy_deg | orientation}"
        if problem is None and "position" in written and not ("orientation" in written or "rpy_deg" in written):
            problem = "a place needs its orientation (rpy_deg or orientation): the tool's is not known in advance"
        if problem is not None:
            raise UserError(f"{marks.value(raw, name)}: place '{name}': {problem}")
        places[name] = canonical(written)
    return CellPlaces(places)


@service_provider(provides=("places",))
def provide(backend: Backend, options: dict[str, Any]) -> None:
    """Service provider (entry point `places` of `bt_runtime.services`): the places of `--places FILE`,
    added to those the backend names (the simulated cell's sites)."""
    path = settings(options).get("places")
    if not path:
        return
    given = read_places(path)
    have = backend.services.get("places")
    backend.services["places"] = have.with_places(given) if isinstance(have, CellPlaces) else given
