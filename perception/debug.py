"""Debug images: detections drawn with their ids, object names and pose axes (cv2.drawFrameAxes)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from bt_runtime.util.errors import UserError
from bt_runtime.util.fileio import write_atomic

from .markers import Marker


def draw_markers(image: np.ndarray, markers: list[Marker], K, dist, names: dict[int, str] | None = None) -> np.ndarray:
    """A copy of the RGB (or grey) image with marker outlines, ids (and names) and axes of posed markers."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB) if image.ndim == 2 else image.copy()
    if not markers:
        return out
    corners = [m.corners.reshape(1, 4, 2).astype(np.float32) for m in markers]
    cv2.aruco.drawDetectedMarkers(out, corners, np.array([[m.id] for m in markers]), borderColor=(0, 255, 0))
    dist = np.zeros(5) if dist is None else np.asarray(dist, dtype=float)
    for m in markers:
        if m.T_cam_tag is not None:
            rvec = cv2.Rodrigues(m.T_cam_tag[:3, :3])[0]
            cv2.drawFrameAxes(out, np.asarray(K, dtype=float), dist, rvec, m.T_cam_tag[:3, 3], m.marker_length / 2)
        if names and m.id in names:
            x, y = m.corners.max(0).astype(int)
            cv2.putText(out, names[m.id], (int(x) + 3, int(y)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 0), 1,
                        cv2.LINE_AA)
    return out


def encode_jpeg(rgb: np.ndarray, quality: int = 80) -> bytes:
    """An RGB image as JPEG bytes."""
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise UserError("cannot encode the camera image as JPEG")
    return data.tobytes()


def save_image(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB image atomically (temporary file, then rename); the format follows the extension."""
    path = Path(path)
    try:
        ok, data = cv2.imencode(path.suffix or ".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR) if rgb.ndim == 3 else rgb)
    except cv2.error:  # OpenCV raises, rather than returns False, for an extension it has no encoder for
        ok = False
    if not ok:
        raise UserError(f"cannot encode an image as '{path.suffix}' for {path}")
    write_atomic(path, data.tobytes())
    return path
