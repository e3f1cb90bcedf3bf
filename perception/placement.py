"""Free spots on a place target: where an object of a given footprint can be put down inside the target's
area, clear of what already stands there.

Footprints are circles (an object may land at any yaw): a round object's radius is half its width, a
square one's half its diagonal. Putting an object down also needs room for the gripper's fingers as they
open (`reach`, from the object's centre): a neighbour closer than that is pushed away. The target's area is a rectangle in its own frame (the glossary's
`place_area`). The free region is rasterised; spots are filled from the area's corner of least x and y
(column by column), which packs identical objects densely, unlike putting the first at the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RESOLUTION = 0.002  # m, raster step
CLEARANCE = 0.004   # m between two footprints, and between a footprint and the area's edge
GRIPPER_REACH = 0.05  # m: the open xArm fingers reach 42.5 mm from the centre, plus 7.5 mm of finger


@dataclass(frozen=True)
class Disc:
    """A footprint on the table: centre (x, y) in the base frame, radius (m)."""

    x: float
    y: float
    radius: float


def footprint_radius(width: float, yaw_symmetry: float) -> float:
    """Radius of the circle an object of `width` covers at any yaw: round (symmetry 360) or square."""
    return width / 2 if yaw_symmetry >= 360 else width / np.sqrt(2)


def on_area(area: tuple[float, float, float, float], origin: tuple[float, float], yaw: float, disc: Disc) -> bool:
    """Whether footprint `disc` (base frame) reaches into `area` of the target's frame at `origin`, turned by
    `yaw` rad (the area's rectangle widened by the footprint's radius)."""
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = disc.x - origin[0], disc.y - origin[1]
    x, y = c * dx + s * dy, -s * dx + c * dy
    x0, x1, y0, y1 = area
    return x0 - disc.radius <= x <= x1 + disc.radius and y0 - disc.radius <= y <= y1 + disc.radius


def free_spots(area: tuple[float, float, float, float], origin: tuple[float, float], yaw: float,
               occupied: list[Disc], radius: float, count: int = 1, reach: float = GRIPPER_REACH,
               clearance: float = CLEARANCE) -> list[tuple[float, float]]:
    """Up to `count` spots (x, y, base frame) for objects of footprint `radius` in `area` = (x min, x max,
    y min, y max) of the target's frame (at `origin`, turned by `yaw` rad): the footprint inside the area,
    and the footprint and the gripper's `reach` clear of `occupied` and of each other; in the order they
    should be used, fewer (or none) when no more fit."""
    keep = max(radius, reach)
    x0, x1, y0, y1 = area
    inset = radius + clearance
    xs = np.arange(x0 + inset, x1 - inset + 1e-9, RESOLUTION)
    ys = np.arange(y0 + inset, y1 - inset + 1e-9, RESOLUTION)
    if not len(xs) or not len(ys):
        return []
    gx, gy = np.meshgrid(xs, ys, indexing="ij")           # x-major: row order is column by column
    c, s = np.cos(yaw), np.sin(yaw)
    bx, by = origin[0] + c * gx - s * gy, origin[1] + s * gx + c * gy
    free = np.ones(gx.shape, bool)
    for disc in occupied:
        free &= np.hypot(bx - disc.x, by - disc.y) >= disc.radius + keep + clearance
    spots: list[tuple[float, float]] = []
    while len(spots) < count and free.any():
        i, j = np.unravel_index(np.flatnonzero(free)[0], free.shape)
        spots.append((float(bx[i, j]), float(by[i, j])))
        free &= np.hypot(bx - bx[i, j], by - by[i, j]) >= radius + keep + clearance
    return spots
