"""How much an open container holds, read from one depth image that looks into it from above.

The level is the liquid's surface (the depth points near the container's axis) above the surface the
container stands on, seen round it in the same image (a plane fitted by RANSAC, so that what stands
beside the container is left out, taken at the container's axis): an error in the camera's pose (the
hand-eye calibration, the arm's own) moves and tilts both alike and cancels. The glossary's `liquid` entry turns the level
into a quantity. A liquid the depth sensor does not see (clear water, to many sensors) reads as the floor:
empty, never more than was poured.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from sklearn.linear_model import RANSACRegressor

from .camera import Frame
from .glossary import ObjectSpec
from .service import VisionError

SURFACE_SHARE = 0.6     # the surface is read inside this share of the inside radius (clear of the walls)
GROUND_RING = (0.01, 0.04)   # the table is read this far outside the container's wall, m
GROUND_FIT = 0.002      # m: ring points this close to the fitted table plane are on it
MIN_POINTS = 50         # depth points needed on the surface and on the ring
STRIDE = 2              # every STRIDE-th pixel in each direction is used


@dataclass(frozen=True)
class LevelReading:
    """A container's contents: `level` m above its inside bottom, `quantity` in the glossary's units, how
    many depth points were on the surface and on the ring round it, and where the table was seen (z, m)."""

    level: float
    quantity: float
    surface_points: int
    ground_points: int
    table_z: float


def points_in_base(frame: Frame, stride: int = STRIDE) -> np.ndarray:
    """The frame's depth pixels (every `stride`-th) as points in the base frame, (N, 3); invalid depths
    dropped."""
    depth = frame.depth[::stride, ::stride].astype(np.float64)
    rows, cols = np.mgrid[0:frame.depth.shape[0]:stride, 0:frame.depth.shape[1]:stride]
    valid = np.isfinite(depth) & (depth > 0)
    pixels = np.stack([cols[valid], rows[valid]], axis=-1).astype(np.float64).reshape(-1, 1, 2)
    rays = cv2.undistortPoints(pixels, frame.K, frame.dist).reshape(-1, 2)   # normalised image coordinates
    z = depth[valid]
    cam = np.column_stack([rays[:, 0] * z, rays[:, 1] * z, z])
    return cam @ frame.T_base_cam[:3, :3].T + frame.T_base_cam[:3, 3]


def read_level(frame: Frame, axis: np.ndarray, spec: ObjectSpec) -> LevelReading:
    """The contents of `spec` (a glossary entry with `liquid`) standing with its axis at `axis` (x, y in the
    base frame, m), from `frame`; VisionError naming why when it cannot be read."""
    if spec.liquid is None:
        raise VisionError(f"{spec.name} has no 'liquid' entry in the glossary: not a container whose level is read")
    if frame.depth is None:
        raise VisionError(f"camera '{frame.camera}' gives no depth image: the level in the {spec.name} cannot be read")
    if frame.T_base_cam is None:
        raise VisionError(f"camera '{frame.camera}' gave a frame without its pose: the {spec.name} cannot be found in it")
    points = points_in_base(frame)
    r = np.hypot(points[:, 0] - axis[0], points[:, 1] - axis[1])
    surface = points[r < SURFACE_SHARE * spec.liquid.radius]
    outside = spec.width / 2
    ground = points[(r > outside + GROUND_RING[0]) & (r < outside + GROUND_RING[1])]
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


def _table_at(ground: np.ndarray, axis: np.ndarray) -> float:
    """Height (m) at `axis` of the plane that most of the ring's points lie on."""
    fit = RANSACRegressor(residual_threshold=GROUND_FIT, random_state=0).fit(ground[:, :2], ground[:, 2])
    return float(fit.predict(np.asarray(axis, float)[:2].reshape(1, 2))[0])
