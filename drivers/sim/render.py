"""Offscreen RGB-D rendering of the cell's cameras (one colour and depth pass per frame)."""

from __future__ import annotations

import mujoco
import numpy as np


class RgbdRenderer:
    """Offscreen renderer of one image size: a frame is one render pass whose colour and depth buffers are
    read together (mujoco.Renderer renders the scene a second time, flat-shaded, for depth).

    Depth of that lit pass: transparent geoms (the glass walls) write none, so depth sees through them as
    a depth sensor mostly does through clear glass; against ray casts it is within 0.3 mm at the wrist
    camera's 0.1-0.6 m and about 1 mm at 2 m (the two-pass depth is exact)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        buffer = (model.vis.global_.offwidth, model.vis.global_.offheight)
        if width > buffer[0] or height > buffer[1]:
            raise ValueError(f"image {width}x{height} is larger than the model's offscreen buffer "
                             f"{buffer[0]}x{buffer[1]} (<visual><global offwidth offheight>)")
        self.model = model
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR   # reversed z: 1 at near, 0 at far
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._option, self._camera = mujoco.MjvOption(), mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)

    def render(self, data: mujoco.MjData, camera: str, depth: bool = True):
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres (None unless `depth`), rows top to bottom."""
        cam = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam < 0:
            raise KeyError(f"no camera named '{camera}' in the cell")
        self._camera.fixedcamid = cam
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._rgb, self._depth if depth else None, self._rect, self._context)
        rgb = self._rgb[::-1].copy()      # OpenGL rows run bottom to top
        if not depth:
            return rgb, None
        near = self.model.vis.map.znear * self.model.stat.extent
        far = self.model.vis.map.zfar * self.model.stat.extent
        return rgb, (near * far / (self._depth[::-1] * (far - near) + near)).astype(np.float32)

    def close(self) -> None:
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None
