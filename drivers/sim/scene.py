"""Seeded placement of the cell's objects on the table.

Each object has a nominal place (the layout in scene.xml) and is moved within a box around it, with a random
yaw, rejecting draws whose footprints (circles) overlap. Seed None keeps the nominal layout.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

# name: (nominal x, y), half-size of the jitter box (m), footprint radius (m), random yaw
PLACEMENT = {
    "basket": ((0.47, 0.30), (0.03, 0.02), 0.13, False),
    "tray": ((0.52, -0.10), (0.03, 0.03), 0.12, False),
    "red_cube": ((0.35, -0.17), (0.05, 0.05), 0.035, True),
    "green_cube": ((0.42, -0.25), (0.05, 0.05), 0.035, True),
    "blue_cube": ((0.30, -0.30), (0.04, 0.04), 0.035, True),
    "bottle_a": ((0.30, 0.08), (0.03, 0.02), 0.045, True),
    "bottle_b": ((0.30, 0.20), (0.03, 0.02), 0.045, True),
    "glass": ((0.50, 0.10), (0.04, 0.03), 0.05, True),
    # scene variants' own objects (scene_insert.xml), placed after the default cell's, so that its layouts
    # stay what they were; an object the model does not have is left out (`present`)
    "hole_block": ((0.24, -0.13), (0.02, 0.02), 0.08, True),
    "peg": ((0.22, -0.25), (0.02, 0.02), 0.03, True),
}
# where an object's centre must stay, however far a randomised layout stretches its box (x and y ranges, m;
# None: open): the glass beyond x 0.54 is out of the arm's reach for the side grasp the shake takes it by
BOUNDS = {"glass": ((None, 0.54), (None, None))}
ATTACHED = {"bottle_a_cap": ("bottle_a", 0.205), "bottle_b_cap": ("bottle_b", 0.205), "glass_lid": ("glass", 0.104)}
HEIGHT = {"red_cube": 0.02, "green_cube": 0.02, "blue_cube": 0.02}


def present(model: mujoco.MjModel) -> tuple[str, ...]:
    """The objects of PLACEMENT that `model` has (its bodies), in PLACEMENT's order."""
    return tuple(n for n in PLACEMENT if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) >= 0)


def layout(rng: np.random.Generator | None, objects: tuple[str, ...], spread: float = 1.0,
           attempts: int = 50) -> dict[str, tuple[np.ndarray, float]]:
    """Object name -> (x, y) and yaw; nominal when `rng` is None; `spread` scales the jitter boxes, each
    side cut at the object's BOUNDS (the same draws: a box inside its bounds is not changed). Objects
    are placed in turn, each away from those before it; when one finds no room (wider boxes let an earlier
    object cover a later one's whole box), the layout starts over, up to `attempts` times (the same rng,
    so a seed still gives one layout). `objects`: the names to place, in PLACEMENT's order (`present`)."""
    for _ in range(attempts if rng is not None else 1):
        placed = _place_in_turn(rng, spread, objects)
        if placed is not None:
            return placed
    raise RuntimeError(f"could not lay the cell out without overlap in {attempts} attempts (spread {spread:g})")


def _place_in_turn(rng: np.random.Generator | None, spread: float,
                   names: tuple[str, ...]) -> dict[str, tuple[np.ndarray, float]] | None:
    placed: dict[str, tuple[np.ndarray, float]] = {}
    for name in names:
        nominal, jitter, radius, spin = PLACEMENT[name]
        reach = _reach(name, nominal, np.asarray(jitter) * spread)
        for _ in range(200):
            if rng is None:
                xy = np.array(nominal, float)
            else:
                u = rng.uniform(-1, 1, 2)
                xy = np.array(nominal) + u * np.where(u > 0, reach[1], reach[0])
            yaw = float(rng.uniform(-np.pi, np.pi)) if (rng is not None and spin) else 0.0
            if all(np.linalg.norm(xy - other) >= radius + PLACEMENT[n][2] for n, (other, _) in placed.items()):
                break
        else:
            return None
        placed[name] = (xy, yaw)
    return placed


def _reach(name: str, nominal, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far (m, per axis) `name` may move from `nominal` towards lower and higher values: `half`, cut
    at its BOUNDS."""
    low, high = half.astype(float).copy(), half.astype(float).copy()
    for axis, (lo, hi) in enumerate(BOUNDS.get(name, ((None, None), (None, None)))):
        if lo is not None:
            low[axis] = min(low[axis], nominal[axis] - lo)
        if hi is not None:
            high[axis] = min(high[axis], hi - nominal[axis])
    return low, high


def apply(model: mujoco.MjModel, data: mujoco.MjData, placed: dict) -> None:
    """Put objects at their places: free bodies through their joints, static ones through body_pos."""
    for name, (xy, yaw) in placed.items():
        set_pose(model, data, name, np.array([xy[0], xy[1], HEIGHT.get(name, 0.0)]), Rotation.from_euler("z", yaw))
    for part, (parent, dz) in ATTACHED.items():
        xy, yaw = placed[parent]
        set_pose(model, data, part, np.array([xy[0], xy[1], dz]), Rotation.from_euler("z", yaw))


def set_pose(model, data, name: str, pos: np.ndarray, rotation: Rotation) -> None:
    """Place body `name` at `pos` (base frame) turned by `rotation` (MuJoCo's w, x, y, z order is written
    here only); a free body also comes to rest."""
    quat_wxyz = rotation.as_quat(scalar_first=True)
    body = model.body(name)
    if body.jntnum[0]:
        adr = model.jnt_qposadr[body.jntadr[0]]
        data.qpos[adr:adr + 3] = pos
        data.qpos[adr + 3:adr + 7] = quat_wxyz
        vadr = model.jnt_dofadr[body.jntadr[0]]
        data.qvel[vadr:vadr + 6] = 0
    else:
        model.body_pos[body.id] = pos
        model.body_quat[body.id] = quat_wxyz
