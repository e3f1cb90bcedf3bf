"""Randomised cells: what each level of `eval --randomize` perturbs, and the cell drawn for one trial.

A level (`LEVELS`: 0, 1, 2) or a scenario file (YAML: `level: N` and any field of `Level` overriding it)
gives ranges; `draw(spec, seed)` picks one cell from them with a generator seeded by the trial seed, so a
seed repeats exactly. A scenario's `layout_seed` stands the objects as that seed does in every trial: one
cell, its camera, physics and person drawn per trial. The simulator backend applies the draw (`apply`, after the cell's reset); the vision
provider (the camera's true mount and calibration, the detector's noise) and the simulated person (reaction
time, refusals) read it from the backend's service "randomization". Level 0 changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from bt_runtime.tree import yamlsource

from . import scene
from .liquid import FILL

SALT = 0x5EED  # the draw's stream differs from the scene's, which uses the bare seed


@dataclass(frozen=True)
class Level:
    """The ranges of one randomisation level (every `*_pct` is a percentage, uniform within +-)."""

    hand_eye_mm: float = 0.0     # the camera's true mount is this far off the hand-eye file, in a random direction
    hand_eye_deg: float = 0.0    # ... and turned this much about a random axis
    focal_pct: float = 0.0       # the believed focal length off the true one by up to this
    principal_px: float = 0.0    # the believed principal point off by up to this, per axis
    corner_px: float = 0.0       # standard deviation of the noise on every detected marker corner
    dropout_pct: float = 0.0     # chance that a detected marker is missed in a frame
    spread_pct: float = 0.0      # the objects' placement boxes this much larger
    friction_pct: float = 0.0    # each object's sliding friction scaled by up to this
    mass_pct: float = 0.0        # each object's mass (and inertia) scaled by up to this
    fill_pct: float = 0.0        # each bottle short of full by up to this
    human_delay_s: float = 2.0   # the person's mean reaction time
    human_jitter_s: float = 0.5  # ... spread uniformly by this
    refusal_pct: float = 0.0     # chance that the person refuses a request
    layout_seed: int | None = None   # a scenario's: the objects stand as this seed stands them in every trial


LEVELS = {
    0: Level(),
    1: Level(hand_eye_mm=2, hand_eye_deg=0.5, focal_pct=1, principal_px=2, corner_px=0.2, dropout_pct=10,
             spread_pct=50, friction_pct=20, mass_pct=20, fill_pct=5, human_delay_s=3, human_jitter_s=1.5,
             refusal_pct=5),
    2: Level(hand_eye_mm=5, hand_eye_deg=1.5, focal_pct=3, principal_px=5, corner_px=0.5, dropout_pct=25,
             spread_pct=100, friction_pct=40, mass_pct=40, fill_pct=15, human_delay_s=5, human_jitter_s=4,
             refusal_pct=15),
}
# The most a scenario may ask of each field: twice level 2 or so for the cell's own, whole percentages for
# chances, below 100 % for scales (a scale of 0 is no object); beyond, the cell is no longer the task's
# (objects placed off the table, a camera that sees nothing), or the value is a typo (1e300).
MAXIMA = {"hand_eye_mm": 20.0, "hand_eye_deg": 5.0, "focal_pct": 10.0, "principal_px": 20.0, "corner_px": 2.0,
          "dropout_pct": 100.0, "spread_pct": 200.0, "friction_pct": 99.0, "mass_pct": 99.0, "fill_pct": 100.0,
          "human_delay_s": 60.0, "human_jitter_s": 60.0, "refusal_pct": 100.0}
FREE_OBJECTS = ("red_cube", "green_cube", "blue_cube", "bottle_a", "bottle_b", "glass")
VARIANT_OBJECTS = ("peg",)   # free objects of scene variants (scene_insert.xml), drawn after the rest
BOTTLES = ("bottle_a", "bottle_b")


class ScenarioError(ValueError):
    """A randomisation option or scenario file that cannot be used (the message names what and where)."""


def spec(value) -> Level:
    """The Level of an option value: None or a level number (int or digits) or a scenario YAML path."""
    if value is None:
        return LEVELS[0]
    text = str(value)
    if text.lstrip("-").isdigit():
        if int(text) not in LEVELS:
            raise ScenarioError(f"randomize: level must be one of {', '.join(map(str, LEVELS))} or a scenario "
                                f"file, got {text}")
        return LEVELS[int(text)]
    return load_scenario(Path(text))


def load_scenario(path: Path) -> Level:
    """A scenario file: `level: N` (default 0) and any Level field overriding it."""
    doc, _, problems = yamlsource.load(path)   # a regular file of at most 2 MB, duplicate keys refused
    if problems:
        raise ScenarioError(f"randomize: scenario file {problems[0]}")
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path}: a scenario is a mapping (level and fields of a level)")
    doc = dict(doc)
    base = doc.pop("level", 0)
    if base not in LEVELS:
        raise ScenarioError(f"{path}: level must be one of {', '.join(map(str, LEVELS))}, got {base!r}")
    known = {f.name for f in fields(Level)}
    layout_seed = doc.pop("layout_seed", None)
    if layout_seed is not None and (isinstance(layout_seed, bool) or not isinstance(layout_seed, int) or layout_seed < 0):
        raise ScenarioError(f"{path}: layout_seed must be a whole number from 0 (a trial seed), got {layout_seed!r}")
    for key, value in doc.items():
        if key not in known:
            raise ScenarioError(f"{path}: unknown field '{key}' (known: level, {', '.join(sorted(known))})")
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= MAXIMA[key]:
            raise ScenarioError(f"{path}: {key} must be a number from 0 to {MAXIMA[key]:g}, got {value!r}")
    return replace(LEVELS[base], layout_seed=layout_seed, **{k: float(v) for k, v in doc.items()})


@dataclass(frozen=True)
class Draw:
    """One randomised cell: the level it came from and the values drawn for the trial's seed."""

    level: Level
    seed: int
    T_mount_error: np.ndarray      # 4x4: the camera's true mount is the hand-eye file's times this
    focal_scale: float             # believed fx, fy = true ones times this
    principal_offset: np.ndarray   # (2,) px added to the believed principal point
    friction: dict[str, float]     # object -> scale
    mass: dict[str, float]         # object -> scale
    fill: dict[str, int]           # bottle -> drops

    @property
    def changes_anything(self) -> bool:
        return self.level != LEVELS[0]

    def believed_K(self, K: np.ndarray) -> np.ndarray:
        """The calibration the vision believes, for a camera whose true matrix is K."""
        out = np.array(K, dtype=float)
        out[0, 0] *= self.focal_scale
        out[1, 1] *= self.focal_scale
        out[:2, 2] += self.principal_offset
        return out


def draw(level: Level, seed: int | None) -> Draw:
    """The cell of `level` for trial `seed` (None counts as 0)."""
    rng = np.random.default_rng([SALT, 0 if seed is None else int(seed)])
    T = np.eye(4)
    T[:3, 3] = _direction(rng) * level.hand_eye_mm / 1000
    T[:3, :3] = Rotation.from_rotvec(_direction(rng) * np.radians(level.hand_eye_deg)).as_matrix()
    focal = 1 + rng.uniform(-1, 1) * level.focal_pct / 100
    principal = rng.uniform(-1, 1, 2) * level.principal_px
    friction = {o: float(1 + rng.uniform(-1, 1) * level.friction_pct / 100) for o in FREE_OBJECTS}
    mass = {o: float(1 + rng.uniform(-1, 1) * level.mass_pct / 100) for o in FREE_OBJECTS}
    fill = {b: int(round(FILL * (1 - rng.uniform(0, 1) * level.fill_pct / 100))) for b in BOTTLES}
    for o in VARIANT_OBJECTS:   # last, so that the default cell's draws stay what they were
        friction[o] = float(1 + rng.uniform(-1, 1) * level.friction_pct / 100)
        mass[o] = float(1 + rng.uniform(-1, 1) * level.mass_pct / 100)
    return Draw(level, 0 if seed is None else int(seed), T, float(focal), principal, friction, mass, fill)


def _direction(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def apply(cell, d: Draw) -> None:
    """Put the draw's physics into a freshly reset cell: the wider layout (the scene's own seeded
    directions, stretched; a scenario's `layout_seed` in place of the trial's), friction, masses, fill
    levels."""
    if not d.changes_anything:
        return
    model = cell.model
    if d.level.spread_pct or d.level.layout_seed is not None:
        rng = np.random.default_rng(d.seed if d.level.layout_seed is None else d.level.layout_seed)
        scene.apply(model, cell.data, scene.layout(rng, scene.present(model), spread=1 + d.level.spread_pct / 100))
    for name in (*FREE_OBJECTS, *(o for o in VARIANT_OBJECTS if o in scene.present(model))):
        body = model.body(name).id
        model.body_mass[body] *= d.mass[name]
        model.body_inertia[body] *= d.mass[name]
        model.geom_friction[model.geom_bodyid == body, 0] *= d.friction[name]
    cell.liquid.reset(d.fill)
    mujoco.mj_forward(model, cell.data)


def describe(levels: dict[int, Level] = LEVELS) -> str:
    """A Markdown table of what each level perturbs (docs/tasks.md carries it)."""
    cube = 1000 * scene.PLACEMENT["red_cube"][1][0]
    rows = [
        ("hand-eye error (camera mount vs file)", lambda v: f"{v.hand_eye_mm:g} mm, {v.hand_eye_deg:g} deg"),
        ("focal length error", lambda v: f"+-{v.focal_pct:g} %"),
        ("principal point error", lambda v: f"+-{v.principal_px:g} px"),
        ("marker corner noise (std)", lambda v: f"{v.corner_px:g} px"),
        ("marker dropout per frame", lambda v: f"{v.dropout_pct:g} %"),
        ("object placement box (a cube's, half-size)",
         lambda v: f"+{v.spread_pct:g} % ({cube * (1 + v.spread_pct / 100):g} mm)"),
        ("object friction", lambda v: f"+-{v.friction_pct:g} %"),
        ("object mass", lambda v: f"+-{v.mass_pct:g} %"),
        ("bottle fill", lambda v: f"100 % to {100 - v.fill_pct:g} %"),
        ("person's reaction time", lambda v: f"{v.human_delay_s:g} +- {v.human_jitter_s:g} s"),
        ("person refuses a request", lambda v: f"{v.refusal_pct:g} %"),
    ]
    head = "| perturbation | " + " | ".join(f"level {n}" for n in levels) + " |"
    lines = [head, "| --- |" + " --- |" * len(levels)]
    lines += [f"| {name} | " + " | ".join(fmt(v) for v in levels.values()) + " |" for name, fmt in rows]
    return "\n".join(lines)
