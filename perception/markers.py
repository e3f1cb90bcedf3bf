"""ArUco markers: detection, sub-pixel corners and the marker pose in the camera frame."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cache

import cv2
import numpy as np

from bt_runtime.util.errors import UserError

from .corners import refine_corners
from .frames import make_T

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.01)


# The most the depth image may rescale a tag's distance (see _depth_fit): a calibration's focal length is
# off by a few percent (level 2: 3 %); beyond, the depth is of something else (an occluder, the background).
MAX_RANGE_CORRECTION = 0.10


@dataclass
class PoseSolution:
    """One of the two poses of a planar square that IPPE finds: T_cam_tag (4x4), its RMS reprojection
    error (pixels) and, with depth, its depth residual (m) and the factor its distance was rescaled by to
    agree with the depth image (`range_scale`, 1 without depth)."""

    T_cam_tag: np.ndarray
    reprojection_error: float
    depth_residual: float | None = None
    range_scale: float = 1.0


@dataclass
class Marker:
    """One detected marker.

    corners: (4, 2) pixels, the marker's own order (top-left, top-right, bottom-right, bottom-left as
    printed). T_cam_tag: 4x4, OpenCV's marker frame (origin at the centre, x right, y up, z out of the
    face) in the camera frame; None when the marker's size is unknown. reprojection_error: RMS pixels of
    the chosen pose (nan without a pose). depth_residual: median |measured - predicted| depth over the
    marker face, m (None without depth). depth_normal: (3,) the unit normal, towards the camera, of the
    plane the depth image shows over the inner half of the face (`depth_normal`; None without depth, or
    where that is not one plane). solutions: every IPPE solution, the lowest reprojection error
    first (the object tracks choose among the plausible ones, perception/tracks.py).
    """

    id: int
    corners: np.ndarray
    T_cam_tag: np.ndarray | None = None
    reprojection_error: float = float("nan")
    marker_length: float | None = None
    depth_residual: float | None = None
    solutions: list[PoseSolution] = field(default_factory=list)
    depth_normal: np.ndarray | None = None

    def plausible(self) -> list[PoseSolution]:
        """The solutions that explain the pixels about as well as the best: within twice its error or half
        a pixel of it (the two mirrored tilts of a small or head-on square fit alike)."""
        if not self.solutions:
            return []
        best = self.solutions[0].reprojection_error
        return [s for s in self.solutions if s.reprojection_error <= max(2.0 * best, best + 0.5)]

    @property
    def centre(self) -> np.ndarray:
        return self.corners.mean(0)


@cache
def aruco_dictionary(name: str):
    """The predefined dictionary called `name` (e.g. "DICT_4X4_50"); UserError for an unknown name."""
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        known = [n for n in dir(cv2.aruco) if n.startswith("DICT_")]
        raise UserError(f"unknown ArUco dictionary '{name}'; known: {', '.join(known)}")
    return cv2.aruco.getPredefinedDictionary(code)


@cache
def _detector(name: str) -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    # Corners are refined afterwards by edge fitting (see corners.py): the detector's own refinement
    # would only cost time.
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    return cv2.aruco.ArucoDetector(aruco_dictionary(name), params)


class MarkerNoise:
    """Detection noise for randomised simulations: each detected marker is missed with probability
    `dropout`, and its corners get Gaussian noise of `corner_px` (std, pixels), from a generator seeded
    by `seed` (the same frames give the same noise)."""

    def __init__(self, corner_px: float = 0.0, dropout: float = 0.0, seed: int | None = None):
        if corner_px < 0 or not 0 <= dropout <= 1:
            raise ValueError(f"marker noise: corner_px >= 0 and dropout in [0, 1], got {corner_px}, {dropout}")
        self.corner_px, self.dropout = float(corner_px), float(dropout)
        self._rng = np.random.default_rng(seed)

    def __call__(self, corners: np.ndarray) -> np.ndarray | None:
        """The corners as detected with noise, or None when the marker is missed."""
        if self.dropout and self._rng.random() < self.dropout:
            return None
        return corners + self._rng.normal(0.0, self.corner_px, corners.shape) if self.corner_px else corners


def detect_markers(image: np.ndarray, camera_matrix, dist_coeffs, marker_length: float | Mapping[int, float] | None,
                   dictionary: str = "DICT_4X4_50", depth: np.ndarray | None = None,
                   noise: MarkerNoise | None = None) -> list[Marker]:
    """Markers in an RGB or grey image, with poses where their size is known.

    marker_length: side of the black square in m, one for all or per id ({id: m}; ids missing from the
    mapping get no pose). depth: optional HxW metres aligned with the image; it settles the two-fold
    ambiguity of a planar pose and gives each marker a depth residual. noise: applied to the refined
    corners before the pose (randomised simulations).
    """
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    K = np.asarray(camera_matrix, dtype=np.float64)
    dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=np.float64)
    corners, ids, _ = _detector(dictionary).detectMarkers(gray)
    if ids is None:
        return []
    cells = aruco_dictionary(dictionary).markerSize + 2
    markers = []
    for c, marker_id in zip(corners, ids.ravel(), strict=True):
        c = c.reshape(4, 2)
        refined = refine_corners(gray, c, cells, K, dist)
        if refined is None:  # an edge out of the image or too faint: settle for the corner windows
            refined = cv2.cornerSubPix(gray, c.reshape(-1, 1, 2).copy(), (3, 3), (-1, -1), _SUBPIX).reshape(4, 2)
        if noise is not None:
            refined = noise(refined.astype(np.float64))
            if refined is None:
                continue
        marker = Marker(int(marker_id), refined.astype(np.float64))
        length = marker_length.get(marker.id) if isinstance(marker_length, Mapping) else marker_length
        if length:
            _estimate_pose(marker, float(length), K, dist, depth)
        markers.append(marker)
    return markers


def marker_points(length: float) -> np.ndarray:
    """The corners in the marker frame, in the order SOLVEPNP_IPPE_SQUARE requires."""
    h = length / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def _estimate_pose(marker: Marker, length: float, K, dist, depth) -> None:
    """Both IPPE solutions; the lower reprojection error wins unless depth says otherwise."""
    n, rvecs, tvecs, errors = cv2.solvePnPGeneric(marker_points(length), marker.corners, K, dist,
                                                  flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not n:
        return
    solutions = []
    for r, t, e in zip(rvecs, tvecs, np.asarray(errors, dtype=float).ravel(), strict=True):
        T = make_T(t.ravel(), cv2.Rodrigues(r)[0])
        solutions.append(_depth_fit(PoseSolution(T, float(e)), marker, K, dist, depth))
    marker.solutions = sorted(solutions, key=lambda s: s.reprojection_error)
    best = marker.solutions[0]
    if best.depth_residual is not None:
        # A planar square seen nearly head-on fits two mirrored tilts almost equally well; among the
        # solutions that explain the pixels, keep the one the depth image agrees with.
        best = min(marker.plausible(), key=lambda s: s.depth_residual)
    marker.T_cam_tag, marker.reprojection_error = best.T_cam_tag, best.reprojection_error
    marker.marker_length, marker.depth_residual = length, best.depth_residual
    if depth is not None:
        marker.depth_normal = depth_normal(marker, K, dist, depth)


FACE_SAMPLES = 5             # per side: the grid of pixels over the inner half of a face that depth_normal fits
MAX_PLANE_RESIDUAL = 0.002   # m RMS: beyond, the depth over the face is not one plane (an edge, an occluder)


def depth_normal(marker: Marker, K, dist, depth: np.ndarray) -> np.ndarray | None:
    """The normal (camera frame, towards the camera) of the plane fitted to the depth image over the inner half
    of the marker's face, or None (too few pixels with depth, or not one plane).

    A face's tilt from its four corners is what an occluder touching one corner corrupts: at level 2 a
    bottle's cap over a corner of the basket's tag put the corner 5 px off and the basket 12 deg tilted
    (seed 4013), whereas the depth camera measures the face's plane itself, and the inner half of the
    face lies on the tag even with a corner a few pixels off."""
    u = 0.5 + 0.5 * ((np.arange(FACE_SAMPLES) + 0.5) / FACE_SAMPLES - 0.5)   # 0.25 .. 0.75 of the face
    s, t = (g.ravel()[:, None] for g in np.meshgrid(u, u))
    c = marker.corners   # bilinear over the quad, in the marker's corner order
    top, bottom = c[0] + s * (c[1] - c[0]), c[3] + s * (c[2] - c[3])
    pixels = top + t * (bottom - top)
    h, w = depth.shape
    cols, rows = np.rint(pixels[:, 0]).astype(int), np.rint(pixels[:, 1]).astype(int)
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    measured = np.full(len(pixels), np.nan)
    measured[inside] = depth[rows[inside], cols[inside]]
    ok = np.isfinite(measured) & (measured > 0)
    if ok.sum() < len(pixels) // 2:
        return None
    sampled = np.column_stack([cols[ok], rows[ok]]).astype(np.float64).reshape(-1, 1, 2)
    rays = np.column_stack([cv2.undistortPoints(sampled, K, dist).reshape(-1, 2), np.ones(int(ok.sum()))])
    points = rays * measured[ok, None]
    _, sv, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    if sv[2] / np.sqrt(len(points)) > MAX_PLANE_RESIDUAL:
        return None
    return -vt[2] if vt[2] @ points.mean(axis=0) > 0 else vt[2]


def _depth_fit(solution: PoseSolution, marker: Marker, K, dist, depth) -> PoseSolution:
    """The solution with its distance taken from the depth image, and the depth residual left.

    A tag's distance from its pixels alone is its size times the focal length over its size in pixels, so
    a focal length calibrated a few percent off puts it that much nearer or farther along its ray (at
    level 2, up to 3 %: 18 mm at 0.6 m), whereas a depth camera measures it. At four pixels half-way
    between the centre and the corners, the depth of the solution's plane along each pixel's ray is
    compared with the measured one: the translation is scaled by their median ratio (by at most
    MAX_RANGE_CORRECTION; else the depth is of something else and the solution is left as it is) and the
    residual is the median |measured - predicted| after it, which tells the two mirrored tilts apart."""
    if depth is None:
        return solution
    pixels = marker.centre + 0.5 * (marker.corners - marker.centre)
    h, w = depth.shape
    cols = np.clip(np.rint(pixels[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.rint(pixels[:, 1]).astype(int), 0, h - 1)
    measured = depth[rows, cols].astype(float)
    sampled = np.column_stack([cols, rows]).astype(np.float64).reshape(-1, 1, 2)
    rays = np.vstack([cv2.undistortPoints(sampled, K, dist).reshape(-1, 2).T, np.ones(len(cols))])
    T = solution.T_cam_tag
    normal = T[:3, 2]
    facing = normal @ rays
    predicted = np.divide(normal @ T[:3, 3], facing, out=np.full(len(cols), np.nan), where=np.abs(facing) > 1e-9)
    ok = np.isfinite(measured) & (measured > 0) & np.isfinite(predicted) & (predicted > 0)
    if not ok.any():
        return solution
    scale = float(np.median(measured[ok] / predicted[ok]))
    if abs(scale - 1.0) > MAX_RANGE_CORRECTION:
        scale = 1.0
    fitted = T.copy()
    fitted[:3, 3] *= scale
    return replace(solution, T_cam_tag=fitted, range_scale=scale,
                   depth_residual=float(np.median(np.abs(measured[ok] - scale * predicted[ok]))))
