"""The camera-source interface: every source returns a `Frame` with what pose estimation needs."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bt_runtime.util.errors import UserError


class CameraError(UserError):
    """No camera, a camera that stopped delivering frames, or a missing camera driver."""


@dataclass
class Frame:
    """One capture.

    rgb: HxWx3 uint8, RGB order. depth: HxW float32 metres along the optical axis (None without depth).
    K: 3x3 camera matrix, dist: distortion coefficients (OpenCV order), timestamp: capture time on the
    source's clock (`CameraSource.now`), T_base_cam: the OpenCV optical frame in the base frame at
    capture time (None when the source does not know where it is).
    """

    rgb: np.ndarray
    K: np.ndarray
    dist: np.ndarray
    timestamp: float
    depth: np.ndarray | None = None
    T_base_cam: np.ndarray | None = None
    camera: str = ""


class CameraSource:
    """A camera: `read()` returns the next Frame; `now()` is the clock its timestamps use."""

    name = "camera"

    def __init__(self, T_base_cam_fn: Callable[[], np.ndarray] | None = None, clock=time.monotonic):
        self._T_base_cam_fn = T_base_cam_fn
        self._clock = clock

    def now(self) -> float:
        return self._clock()

    def T_base_cam(self) -> np.ndarray | None:
        """Where the camera is now (called at capture time); None when no pose function was given."""
        return None if self._T_base_cam_fn is None else np.asarray(self._T_base_cam_fn(), dtype=float)

    def read(self) -> Frame:
        raise NotImplementedError

    def close(self) -> None:
        """Release the device (nothing to do by default)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def intrinsics_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """Camera matrix of a pinhole with vertical field of view `fovy_deg` and square pixels (MuJoCo's model).

    fx = fy = (H/2)/tan(fovy/2). The principal point is the image centre in OpenCV's pixel convention,
    where pixel centres sit on integers: ((W-1)/2, (H-1)/2). Using W/2 shifts every pose by half a pixel
    (about 0.4 mm at 0.5 m with a 640x480 45 degree camera).
    """
    f = (height / 2.0) / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def parse_numbers(text: str, option: str, counts: tuple[int, ...]) -> list[float]:
    """The comma-separated numbers of an option's value (`--dist 0.1,0,0,0`); UserError naming `option`
    unless there are `counts` of them."""
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in counts:
        raise UserError(f"{option}: expected {' or '.join(map(str, counts))} comma-separated numbers, got '{text}'")
    return values


def parse_camera_matrix(text: str, option: str = "--camera-matrix") -> np.ndarray:
    """The 3x3 camera matrix K of "FX,FY,CX,CY" (pixels)."""
    fx, fy, cx, cy = parse_numbers(text, option, (4,))
    if not (all(map(math.isfinite, (fx, fy, cx, cy))) and fx > 0 and fy > 0 and cx >= 0 and cy >= 0):
        raise UserError(f"{option}: the focal lengths FX, FY must be positive and the centre CX, CY at least 0, "
                        f"all finite; got '{text}'")
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
