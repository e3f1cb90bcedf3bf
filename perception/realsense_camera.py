"""Intel RealSense (D435) colour + aligned depth through pyrealsense2 (extra `real`). Untested here: no device."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np

from .camera import CameraError, CameraSource, Frame

log = logging.getLogger("perception.realsense")


class RealSenseCamera(CameraSource):
    """Colour frames with depth aligned to them; intrinsics and distortion as the camera reports them."""

    def __init__(self, width: int = 640, height: int = 480, fps: int = 30, serial: str | None = None,
                 T_base_cam_fn: Callable[[], np.ndarray] | None = None, clock=time.monotonic,
                 name: str = "realsense"):
        super().__init__(T_base_cam_fn, clock)
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise CameraError("RealSenseCamera needs pyrealsense2: pip install 'bt-runtime[real]'") from None
        self.name = name
        config = rs.config()
        if serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise CameraError(f"cannot start RealSense camera {serial or '(any)'}: {exc}") from None
        self._align = rs.align(rs.stream.color)
        self._depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.K = np.array([[intr.fx, 0.0, intr.ppx], [0.0, intr.fy, intr.ppy], [0.0, 0.0, 1.0]])
        self.dist = np.asarray(intr.coeffs, dtype=float)
        model = str(intr.model).split(".")[-1]
        log.info("RealSense colour intrinsics: %s, distortion %s %s", self.K.tolist(), model, self.dist.tolist())
        if model != "brown_conrady" and np.any(self.dist):
            log.warning("RealSense distortion model %s is not OpenCV's (Brown-Conrady): its coefficients %s are "
                        "used as OpenCV's; marker poses may be off near the image edges", model, self.dist.tolist())
        self._started = True

    def read(self) -> Frame:
        try:
            frames = self._align.process(self._pipeline.wait_for_frames())
        except RuntimeError as exc:
            raise CameraError(f"RealSense camera delivered no frame: {exc}") from None
        # the pose once the frame is here: closer to its capture than before the wait (up to a frame period)
        T_base_cam = self.T_base_cam()
        stamp = self.now()
        rgb = np.asanyarray(frames.get_color_frame().get_data()).copy()
        depth = np.asanyarray(frames.get_depth_frame().get_data()).astype(np.float32) * self._depth_scale
        return Frame(rgb=rgb, depth=depth, K=self.K.copy(), dist=self.dist.copy(), timestamp=stamp,
                     T_base_cam=T_base_cam, camera=self.name)

    def close(self) -> None:
        if self._started:   # a second pipeline.stop() raises
            self._started = False
            self._pipeline.stop()
