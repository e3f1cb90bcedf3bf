"""The cell as the teaching page shows it: an orbiting camera (`Orbit`) and frames rendered offscreen
(`FrameRenderer`, MuJoCo's own renderer) as JPEG, each with the camera it was drawn from, so that the page
maps a pixel to a point of the table plane with the very camera of the picture under the cursor."""

from __future__ import annotations

import math
import threading
from contextlib import AbstractContextManager
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

WIDTH, HEIGHT = 640, 480   # the cell's offscreen buffer (scene.xml's <global offwidth offheight>)
JPEG_QUALITY = 80


@dataclass
class Orbit:
    """A camera circling `lookat`: azimuth and elevation in degrees (MuJoCo's free camera), distance in m."""

    azimuth: float = 180.0
    elevation: float = -50.0
    distance: float = 1.25
    lookat: tuple[float, float, float] = (0.38, 0.0, 0.05)

    def update(self, values: dict) -> None:
        """Take the page's `azimuth`, `elevation`, `distance`, `lookat` (each optional), clamped to a view
        of the table from above (elevation -89..-5 deg, distance 0.3..3 m, lookat within 2 m)."""
        def number(name, low, high):
            value = values.get(name, getattr(self, name))
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"camera {name} must be a number, got {value!r}")
            return min(max(float(value), low), high)

        self.azimuth = number("azimuth", -1e6, 1e6) % 360.0
        self.elevation = number("elevation", -89.0, -5.0)
        self.distance = number("distance", 0.3, 3.0)
        lookat = values.get("lookat", self.lookat)
        if not (isinstance(lookat, (list, tuple)) and len(lookat) == 3
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in lookat)):
            raise ValueError(f"camera lookat must be [x, y, z] in m, got {lookat!r}")
        x, y, z = (min(max(float(v), -2.0), 2.0) for v in lookat)
        self.lookat = (x, y, z)

    def mjv(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.azimuth, cam.elevation, cam.distance = self.azimuth, self.elevation, self.distance
        cam.lookat[:] = self.lookat
        return cam


class FrameRenderer:
    """JPEG frames of a model from an `Orbit`, rendered in the thread that calls `render` (the GL context
    lives there). The scene is copied under the caller's lock on the simulation; the drawing and the
    encoding run without it."""

    def __init__(self):
        self._renderer: mujoco.Renderer | None = None
        self._model: mujoco.MjModel | None = None
        self._lock = threading.Lock()

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, orbit: Orbit,
               sim_lock: AbstractContextManager) -> tuple[bytes, dict]:
        """A JPEG of `data` seen from `orbit`, and that camera as the page projects with it: position,
        forward and up unit vectors, tan of half the vertical field of view, aspect (width / height). A
        model other than the last one's (a new scene) gets a renderer of its own."""
        with self._lock:
            if self._renderer is not None and model is not self._model:
                self._renderer.close()
                self._renderer = None
            if self._renderer is None:
                self._renderer, self._model = mujoco.Renderer(model, HEIGHT, WIDTH), model
            renderer = self._renderer
            with sim_lock:
                renderer.update_scene(data, camera=orbit.mjv())
            rgb = renderer.render()
            # a mono picture is drawn from the average of the scene's two (stereo) eyes
            eye = mujoco.mjv_averageCamera(renderer.scene.camera[0], renderer.scene.camera[1])
            camera = {"pos": [float(v) for v in eye.pos], "forward": [float(v) for v in eye.forward],
                      "up": [float(v) for v in eye.up], "tan": float(eye.frustum_top / eye.frustum_near),
                      "aspect": WIDTH / HEIGHT}
        ok, jpeg = cv2.imencode(".jpg", np.ascontiguousarray(rgb[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise RuntimeError("OpenCV could not encode the frame as JPEG")
        return jpeg.tobytes(), camera

    def close(self) -> None:
        with self._lock:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None
