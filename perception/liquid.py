"""How much an open container holds, read from one depth image that looks into it from above.

The level is the liquid's surface (the depth points near the container's axis) above the surface the
container stands on, seen round it in the same image (a plane fitted by RANSAC, so that what stands
beside the container is left out, taken at the container's axis): an error in the camera's pose (the
hand-eye calibration, the arm's own) moves and tilts both alike and cancels. The glossary's `liquid` entry turns the level
into a quantity. A liquid the depth sensor does not see (clear water, to many sensors) reads as the floor:
empty, never more than was poured.

A spill is read from the same image (`read_spill`): the pixels of the liquid's colour (the glossary's) lying
on the table round the container, out to `reach`, each holding its height above the table (a plane fitted
by RANSAC to the rest of that disc, then refitted to its points near it) times the patch of table it
covers. What the check cannot see:
a clear liquid (no colour: it refuses, it does not read "nothing"), a film thinner than the depth noise
(counted by colour, with its height as measured), liquid under or behind an object or out of view (`seen`
is the share of the table round the container that the camera sees), liquid on an object or off the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from sklearn.linear_model import LinearRegression, RANSACRegressor

from .camera import Frame
from .glossary import ObjectSpec
from .service import VisionError

SPILL_REACH = 0.25      # m from the container's axis: where spilt liquid is looked for (the wrist camera, 42 cm
                        # over the table, sees 20 to 26 cm round it)
SPILL_LAYER = 0.015     # m: liquid on the table lies lower than this; the liquid's colour higher up is an object
                        # (the blue cube's top; its sides, low down, are a band too small to count)
SPILL_MIN_AREA = 2e-4   # m^2: a patch of the liquid's colour smaller than this (2 cm^2) is not counted
HUE_TOLERANCE = 10      # OpenCV hue units (2 deg each) between a pixel and the liquid's colour
SURFACE_SHARE = 0.6     # the surface is read inside this share of the inside radius (clear of the walls)
GROUND_RING = (0.01, 0.04)   # the table is read this far outside the container's wall, m
GROUND_FIT = 0.002      # m: ring points this close to the fitted table plane are on it
TABLE_FIT = 0.003       # m: the table round a spill is refitted to its points this close to that plane, which
                        # sets the puddles' 3 mm: a depth sensor's noise spreads them wider than GROUND_FIT
MIN_POINTS = 50         # depth points needed on the surface and on the ring
STRIDE = 2              # every STRIDE-th pixel in each direction is used
RANSAC_POINTS = 4000    # about this many of the table's points fit its plane


@dataclass(frozen=True)
class LevelReading:
    """A container's contents: `level` m above its inside bottom, `quantity` in the glossary's units, how
    many depth points were on the surface and on the ring round it, and where the table was seen (z, m)."""

    level: float
    quantity: float
    surface_points: int
    ground_points: int
    table_z: float


@dataclass(frozen=True)
class SpillReading:
    """Liquid seen on the table round a container: `quantity` in mL over `area` m^2, `patches` (x, y, mL)
    in the base frame, largest first, and `seen`, the share of the table within `reach` m of the container's
    axis (outside its wall) that the camera saw (the rest hidden by objects or out of view)."""

    quantity: float
    area: float
    patches: tuple[tuple[float, float, float], ...]
    seen: float
    reach: float


def points_in_base(frame: Frame, stride: int = STRIDE) -> np.ndarray:
    """The frame's depth pixels (every `stride`-th) as points in the base frame, (N, 3); invalid depths
    dropped."""
    grid = _grid(frame, stride)
    return grid[np.isfinite(grid[..., 2])]


def _grid(frame: Frame, stride: int) -> np.ndarray:
    """Every `stride`-th pixel of the frame as its point in the base frame, (H', W', 3); NaN where the depth
    is invalid."""
    depth = frame.depth[::stride, ::stride].astype(np.float64)
    rows, cols = np.mgrid[0:frame.depth.shape[0]:stride, 0:frame.depth.shape[1]:stride]
    pixels = np.stack([cols, rows], axis=-1).astype(np.float64).reshape(-1, 1, 2)
    rays = cv2.undistortPoints(pixels, frame.K, frame.dist).reshape(depth.shape + (2,))   # normalised coordinates
    cam = np.dstack([rays * depth[..., None], depth])
    base = cam @ frame.T_base_cam[:3, :3].T + frame.T_base_cam[:3, 3]
    base[~(np.isfinite(depth) & (depth > 0))] = np.nan
    return base


def _check(frame: Frame, spec: ObjectSpec, what: str) -> None:
    """VisionError naming why `what` in `spec` cannot be read from `frame`."""
    if spec.liquid is None:
        raise VisionError(f"{spec.name} has no 'liquid' entry in the glossary: not a container whose level is read")
    if frame.depth is None:
        raise VisionError(f"camera '{frame.camera}' gives no depth image: {what} cannot be read")
    if frame.T_base_cam is None:
        raise VisionError(f"camera '{frame.camera}' gave a frame without its pose: the {spec.name} cannot be found in it")


def read_level(frame: Frame, axis: np.ndarray, spec: ObjectSpec) -> LevelReading:
    """The contents of `spec` (a glossary entry with `liquid`) standing with its axis at `axis` (x, y in the
    base frame, m), from `frame`; VisionError naming why when it cannot be read. Ring pixels of the liquid's
    colour (a spill beside the container) are not taken for the table."""
    _check(frame, spec, f"the level in the {spec.name}")
    grid = _grid(frame, STRIDE)
    valid = np.isfinite(grid[..., 2])
    r = np.hypot(grid[..., 0] - axis[0], grid[..., 1] - axis[1])
    surface = grid[valid & (r < SURFACE_SHARE * spec.liquid.radius)]
    outside = spec.width / 2
    ring = valid & (r > outside + GROUND_RING[0]) & (r < outside + GROUND_RING[1])
    ground = grid[ring & ~_liquid_coloured(frame, spec, STRIDE)]
    if len(surface) < MIN_POINTS or len(ground) < MIN_POINTS:
        raise VisionError(f"the {spec.name} at {np.round(axis[:2], 3).tolist()} is not in view from here: "
                          f"{len(surface)} depth points inside it and {len(ground)} on the table round it "
                          f"({MIN_POINTS} needed each)")
    table = _table_at(ground, axis)
    top = float(np.median(surface[:, 2])) - table
    if top > spec.height + 0.005:
        raise VisionError(f"the {spec.name} is covered (its lid?): the surface inside it is seen {1000 * top:.0f} mm "
                          f"above the table, over its {1000 * spec.height:.0f} mm rim")
    level = max(0.0, top - spec.liquid.floor)
    return LevelReading(level, spec.liquid.millilitres(level), len(surface), len(ground), table)


def read_spill(frame: Frame, axis: np.ndarray, spec: ObjectSpec, reach: float = SPILL_REACH) -> SpillReading:
    """The liquid seen on the table round `spec` (a glossary entry with `liquid` and its `colour`) standing
    with its axis at `axis` (x, y in the base frame, m), out to `reach` m from it, from `frame`; VisionError
    naming why when it cannot be looked for (a clear liquid: no colour)."""
    _check(frame, spec, f"a spill round the {spec.name}")
    if spec.liquid.colour is None:
        raise VisionError(f"the glossary gives the {spec.name}'s liquid no colour (a clear liquid): a spill of it "
                          "cannot be told from the table by colour, nor, to many depth sensors, by depth; "
                          "not looked for")
    grid = _grid(frame, STRIDE)
    valid = np.isfinite(grid[..., 2])
    r = np.where(valid, np.hypot(grid[..., 0] - axis[0], grid[..., 1] - axis[1]), np.inf)
    inner = spec.width / 2 + GROUND_RING[0] / 2   # clear of the wall
    around = valid & (r > inner) & (r < reach)
    coloured = _liquid_coloured(frame, spec, STRIDE)
    table_points = grid[around & ~coloured & (r > spec.width / 2 + GROUND_RING[0])]
    if len(table_points) < MIN_POINTS:
        raise VisionError(f"the table round the {spec.name} at {np.round(axis[:2], 3).tolist()} is not in view from "
                          f"here: {len(table_points)} depth points on it ({MIN_POINTS} needed)")
    plane = _table_plane(table_points[::max(1, len(table_points) // RANSAC_POINTS)])
    for _ in range(2):   # refit to every point near it: a noisy table's points spread wider than GROUND_FIT
        near = np.abs(table_points[:, 2] - plane.predict(table_points[:, :2])) < TABLE_FIT
        plane = LinearRegression().fit(table_points[near, :2], table_points[near, 2])
    table_z = plane.predict(np.nan_to_num(grid[..., :2]).reshape(-1, 2)).reshape(r.shape)
    height = np.where(valid, grid[..., 2] - table_z, np.nan)
    area = _pixel_area(frame, grid, STRIDE)
    low = around & (np.abs(height) < SPILL_LAYER)   # the table and what lies on it, not what stands on it
    liquid = (low & coloured).astype(np.uint8)
    count, labels = cv2.connectedComponents(liquid, connectivity=8)
    patches, spilt = [], np.zeros(r.shape, bool)
    for label in range(1, count):
        patch = labels == label
        if area[patch].sum() < SPILL_MIN_AREA:
            continue
        spilt |= patch
        centre = np.average(grid[patch][:, :2], axis=0, weights=area[patch])
        ml = 1e6 * float(np.sum(np.clip(height[patch], 0.0, None) * area[patch]))
        patches.append((float(centre[0]), float(centre[1]), ml))
    seen = float(min(1.0, area[low].sum() / (np.pi * (reach**2 - inner**2))))
    return SpillReading(sum(p[2] for p in patches), float(area[spilt].sum()),
                        tuple(sorted(patches, key=lambda p: -p[2])), seen, reach)


def _liquid_coloured(frame: Frame, spec: ObjectSpec, stride: int) -> np.ndarray:
    """Where (every `stride`-th pixel) the frame shows the liquid's colour (its hue, and at least half its
    saturation); nowhere for a clear liquid."""
    rgb = frame.rgb[::stride, ::stride]
    if spec.liquid is None or spec.liquid.colour is None:
        return np.zeros(rgb.shape[:2], bool)
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV).astype(np.int16)
    want = cv2.cvtColor(np.uint8([[spec.liquid.colour]]), cv2.COLOR_RGB2HSV)[0, 0].astype(np.int16)
    hue = np.abs(hsv[..., 0] - want[0])
    hue = np.minimum(hue, 180 - hue)   # OpenCV's hue wraps at 180
    return (hue <= HUE_TOLERANCE) & (hsv[..., 1] >= want[1] // 2) & (hsv[..., 2] >= 40)


def _pixel_area(frame: Frame, grid: np.ndarray, stride: int) -> np.ndarray:
    """The patch of the table (m^2) each grid pixel covers: its solid angle (the pixel's, cos a / (fx fy) off
    the optical axis by a) at its distance, leaning by the angle b between its ray and the vertical:
    stride^2 z^2 cos a / (fx fy cos b), z its depth."""
    depth = frame.depth[::stride, ::stride].astype(np.float64)
    ray = grid - frame.T_base_cam[:3, 3]
    length = np.linalg.norm(ray, axis=-1)
    cos_a, cos_b = depth / length, np.abs(ray[..., 2]) / length
    return np.nan_to_num(stride**2 * depth**2 * cos_a / (frame.K[0, 0] * frame.K[1, 1] * cos_b))


def _table_plane(ground: np.ndarray) -> RANSACRegressor:
    """The plane (z of x, y) that most of `ground`'s points lie on."""
    return RANSACRegressor(residual_threshold=GROUND_FIT, random_state=0).fit(ground[:, :2], ground[:, 2])


def _table_at(ground: np.ndarray, axis: np.ndarray) -> float:
    """Height (m) at `axis` of the plane that most of the ring's points lie on."""
    return float(_table_plane(ground).predict(np.asarray(axis, float)[:2].reshape(1, 2))[0])
