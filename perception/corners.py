"""Sub-pixel marker corners by fitting straight lines to the four outer edges of the marker.

Why by hand: ArUco's SUBPIX refinement (cv2.cornerSubPix) looks at a small window around each corner,
where blur rounds the corner off; on MuJoCo renders from 0.3 to 0.7 m it leaves poses about 4 mm off.
APRILTAG refinement fits edges and is accurate, but runs the AprilTag quad detector over the whole
frame: here it cut throughput to a quarter of plain detection, and still left ~1 mm median error. Here each edge is located with sub-pixel precision
at a few dozen points along it (the intensity profile across the edge, where it crosses half-way between
the black border and the white margin), a line is fitted through them, and adjacent lines are
intersected. Only pixels within a cell of the edges are read (~0.5 ms per marker, mostly numpy call
overhead), independent of the frame size.
"""

from __future__ import annotations

import cv2
import numpy as np

_MIN_CONTRAST = 20.0  # grey levels between the black border and the white margin


def refine_corners(gray: np.ndarray, corners: np.ndarray, cells: int, K=None, dist=None,
                   iterations: int = 2) -> np.ndarray | None:
    """Refined (4, 2) corners (same order as given), or None when an edge cannot be measured.

    gray: the uint8 image; corners: the detector's (4, 2) corners in the marker's order; cells: cells
    across the marker including its black border (dictionary markerSize + 2). With distortion (K, dist),
    edge points are undistorted before the line fit, and the corners are distorted back.
    """
    c = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    start = c.copy()
    distorted = dist is not None and np.any(np.asarray(dist) != 0)
    for it in range(iterations):
        side = np.linalg.norm(np.roll(c, -1, 0) - c, axis=1)
        if side.min() < 4:
            return None
        cell = side.mean() / cells
        # Profiles reach into the black border and the white margin but not past them (one cell each);
        # the second pass starts closer to the edge and looks less far.
        half = max(1.5, (0.7 if it == 0 else 0.45) * cell)
        edge_points = _edge_points(gray, c, side, half)
        if edge_points is None:
            return None
        if distorted:
            edge_points = [cv2.undistortPoints(p.reshape(-1, 1, 2), K, dist, P=K).reshape(-1, 2) for p in edge_points]
        lines = [_fit_line(p) for p in edge_points]
        new = np.array([_intersect(lines[k - 1], lines[k]) for k in range(4)])
        if distorted:
            new = _distort(new, K, dist)
        c = new
    if np.abs(c - start).max() > max(1.5, 0.5 * side.mean() / cells):
        return None  # the fit walked away from the detection: keep the detector's corners
    return c


def _edge_points(gray, c, side, half, step=0.25):
    """Per side, the sub-pixel points where the profile across the edge crosses mid-grey."""
    a, b = c, np.roll(c, -1, 0)
    u = (b - a) / side[:, None]
    n = np.stack([u[:, 1], -u[:, 0]], 1)
    n *= np.sign(np.einsum("ij,ij->i", n, (a + b) / 2 - c.mean(0)))[:, None]  # outward normals
    m = int(np.clip(side.min() / 1.5, 6, 40))
    t = np.linspace(0.12, 0.88, m)  # stay off the corners, where two edges blur together
    s = np.arange(-half, half + 1e-9, step)
    base = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]  # (4, m, 2)
    pts = base[:, :, None, :] + s[None, None, :, None] * n[:, None, None, :]  # (4, m, S, 2)
    # Read a float crop around the marker only (interpolated grey levels keep their fractions).
    x0, y0 = np.floor(pts.reshape(-1, 2).min(0)).astype(int) - 1
    x1, y1 = np.ceil(pts.reshape(-1, 2).max(0)).astype(int) + 2
    h, w = gray.shape
    if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
        return None
    roi = gray[y0:y1, x0:x1].astype(np.float32)
    map_x = (pts[..., 0] - x0).astype(np.float32).reshape(4 * m, -1)
    map_y = (pts[..., 1] - y0).astype(np.float32).reshape(4 * m, -1)
    prof = cv2.remap(roi, map_x, map_y, cv2.INTER_LINEAR)
    lo, hi = prof.min(1), prof.max(1)
    mid = (lo + hi)[:, None] / 2
    first = np.argmax(prof > mid, axis=1)  # first sample brighter than mid-grey, walking outwards
    good = (first > 0) & (hi - lo > _MIN_CONTRAST)
    i1 = np.clip(first, 1, len(s) - 1)
    rows = np.arange(4 * m)
    p0, p1 = prof[rows, i1 - 1], prof[rows, i1]
    frac = (mid[:, 0] - p0) / np.where(p1 == p0, 1.0, p1 - p0)
    offset = s[i1 - 1] + frac * step
    points = base.reshape(-1, 2) + offset[:, None] * np.repeat(n, m, 0)
    good, points = good.reshape(4, m), points.reshape(4, m, 2)
    if (good.sum(1) < 3).any():
        return None
    return [points[k][good[k]] for k in range(4)]


def _fit_line(points):
    """Total least squares: (a point on the line, its unit direction), the principal axis in closed form."""
    centre = points.mean(0)
    d = points - centre
    angle = 0.5 * np.arctan2(2.0 * (d[:, 0] @ d[:, 1]), d[:, 0] @ d[:, 0] - d[:, 1] @ d[:, 1])
    return centre, np.array([np.cos(angle), np.sin(angle)])


def _intersect(l1, l2):
    (p, dp), (q, dq) = l1, l2
    w = q - p
    s = (w[0] * dq[1] - w[1] * dq[0]) / (dp[0] * dq[1] - dp[1] * dq[0])  # Cramer's rule, 2x2
    return p + s * dp


def _distort(pixels, K, dist):
    """Undistorted pixel coordinates back to the distorted image."""
    rays = cv2.convertPointsToHomogeneous(cv2.undistortPoints(pixels.reshape(-1, 1, 2), K, None))
    img, _ = cv2.projectPoints(rays.reshape(-1, 3), np.zeros(3), np.zeros(3), K, dist)
    return img.reshape(-1, 2)
