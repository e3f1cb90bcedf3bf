"""A calibrated camera read through cv2.VideoCapture (a device index, a video file or a stream URL)."""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np

from .camera import CameraError, CameraSource, Frame


class OpenCVCamera(CameraSource):
    """RGB frames from `cv2.VideoCapture(device)`; the intrinsics come from a calibration (no depth)."""

    def __init__(self, device: int | str, camera_matrix, dist_coeffs=None, width: int | None = None,
                 height: int | None = None, T_base_cam_fn: Callable[[], np.ndarray] | None = None,
                 clock=time.monotonic, name: str = "opencv"):
        super().__init__(T_base_cam_fn, clock)
        self.name = name
        self.K = np.asarray(camera_matrix, dtype=float).reshape(3, 3)
        self.dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=float).ravel()
        self._cap = cv2.VideoCapture(device)
        if not self._cap.isOpened():
            raise CameraError(f"cannot open camera {device!r} with cv2.VideoCapture: no such device, "
                              "busy, or no backend for it")
        if width:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        if isinstance(device, int):
            # a live camera: keep no queue, so a frame is not older than the wrist pose it is paired with
            # (backends without the property ignore it)
            self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self._device = device

    def read(self) -> Frame:
        T_base_cam = self.T_base_cam()
        ok, bgr = self._cap.read()
        stamp = self.now()
        if not ok or bgr is None:
            raise CameraError(f"camera {self._device!r} delivered no frame (unplugged or end of stream)")
        return Frame(rgb=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), K=self.K.copy(), dist=self.dist.copy(),
                     timestamp=stamp, T_base_cam=T_base_cam, camera=self.name)

    def close(self) -> None:
        self._cap.release()
