"""Free spots on a place target: where an object of a given footprint can be put down inside the target's
area, clear of what already stands there.

Footprints are circles (an object may land at any yaw): a round object's radius is half its width, a
square one's half its diagonal. Putting an object down also needs room for the gripper's fingers as they
open (`reach`, from the object's centre): a neighbour closer than that is pushed away. The target's area is a rectangle in its own frame (the glossary's
`place_area`). The free region is rasterised; spots are filled from the area's corner of least x and y
(column by column), which packs identical objects densely, unlike putting the first at the centre.
When no spot leaves the fingers' reach clear, the spot is the free cell farthest from what stands there,
footprints apart: the opening fingers may nudge a neighbour then. Packed densely, the basket's third cube
has room for its fingers only if the two before landed, and were seen, exactly on their spots; at level 2
they were 1 to 2.5 cm off (seeds 4005 and 4011), and there was no spot at all.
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
    should be used, fewer (or none) when no more fit. With none that fits so, the one spot farthest from
    `occupied` with the footprints apart (see the module docstring), or none."""
    spots = _packed(area, origin, yaw, occupied, radius, count, max(radius, reach), clearance)
    if spots or not occupied:
        return spots
    return _emptiest(area, origin, yaw, occupied, radius, clearance)


def _cells(area, origin, yaw, radius: float, clearance: float):
    """The raster of centres inside `area` (footprint and `clearance` inside), (i, j) x-major, in the base
    frame; None when the area is smaller than the footprint."""
    x0, x1, y0, y1 = area
    inset = radius + clearance
    xs = np.arange(x0 + inset, x1 - inset + 1e-9, RESOLUTION)
    ys = np.arange(y0 + inset, y1 - inset + 1e-9, RESOLUTION)
    if not len(xs) or not len(ys):
        return None
    gx, gy = np.meshgrid(xs, ys, indexing="ij")           # x-major: row order is column by column
    c, s = np.cos(yaw), np.sin(yaw)
    return origin[0] + c * gx - s * gy, origin[1] + s * gx + c * gy


def _emptiest(area, origin, yaw, occupied: list[Disc], radius: float, clearance: float) -> list[tuple[float, float]]:
    """[the cell whose footprint stays farthest from those of `occupied`], or [] when none stays clear."""
    cells = _cells(area, origin, yaw, radius, clearance)
    if cells is None:
        return []
    bx, by = cells
    room = np.min([np.hypot(bx - d.x, by - d.y) - d.radius for d in occupied], axis=0) - radius
    k = int(np.argmax(room))
    if room.ravel()[k] < clearance:
        return []
    return [(float(bx.ravel()[k]), float(by.ravel()[k]))]


def _packed(area, origin, yaw, occupied: list[Disc], radius: float, count: int, keep: float,
            clearance: float) -> list[tuple[float, float]]:
    """free_spots' dense packing, each footprint `keep` plus `clearance` clear of the others' footprints."""
    cells = _cells(area, origin, yaw, radius, clearance)
    if cells is None:
        return []
    bx, by = cells
    free = np.ones(bx.shape, bool)
    for disc in occupied:
        free &= np.hypot(bx - disc.x, by - disc.y) >= disc.radius + keep + clearance
    spots: list[tuple[float, float]] = []
    while len(spots) < count and free.any():
        i, j = np.unravel_index(np.flatnonzero(free)[0], free.shape)
        spots.append((float(bx[i, j]), float(by[i, j])))
        free &= np.hypot(bx - bx[i, j], by - by[i, j]) >= radius + keep + clearance
    return spots
