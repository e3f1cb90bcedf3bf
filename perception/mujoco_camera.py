"""A camera of any MuJoCo model, rendered offscreen (MUJOCO_GL=egl renders on the CPU here)."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from .camera import CameraError, CameraSource, Frame, intrinsics_from_fovy
from .frames import R_MJCAM_CVCAM, make_T


class MujocoCamera(CameraSource):
    """Renders `camera_name` of (model, data) as it is now; the caller steps the simulation.

    T_base_cam defaults to the camera's world pose turned into the OpenCV optical frame (the world frame
    taken as the base frame); pass `T_base_cam_fn` to use another chain, e.g. the arm's TCP pose times the
    hand-eye extrinsics. Timestamps are simulation time (`data.time`). `depth=False` skips the second
    (depth) render pass.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera_name: str, width: int = 640,
                 height: int = 480, T_base_cam_fn: Callable[[], np.ndarray] | None = None, *, depth: bool = True):
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
        if cam_id < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise CameraError(f"MuJoCo model has no camera '{camera_name}'; cameras: {', '.join(names) or 'none'}")
        super().__init__(T_base_cam_fn or self._world_pose, clock=lambda: float(data.time))
        self.name, self.model, self.data, self._cam_id = camera_name, model, data, cam_id
        self.width, self.height, self.depth = int(width), int(height), depth
        # The offscreen buffer must hold the image; growing it only affects renderers made from now on.
        glob = model.vis.global_
        glob.offwidth, glob.offheight = max(glob.offwidth, self.width), max(glob.offheight, self.height)
        try:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
        except Exception as exc:  # no GL context (MUJOCO_GL unset, no EGL)
            raise CameraError(f"cannot render MuJoCo camera '{camera_name}': {exc} (set MUJOCO_GL=egl)") from None
        self.K = intrinsics_from_fovy(float(model.cam_fovy[cam_id]), self.width, self.height)
        self.dist = np.zeros(5)

    def _world_pose(self) -> np.ndarray:
        R = self.data.cam_xmat[self._cam_id].reshape(3, 3) @ R_MJCAM_CVCAM
        return make_T(self.data.cam_xpos[self._cam_id], R)

    def read(self) -> Frame:
        T_base_cam = self.T_base_cam()
        r = self._renderer
        r.update_scene(self.data, camera=self._cam_id)
        rgb = r.render().copy()
        depth = None
        if self.depth:
            r.enable_depth_rendering()
            try:
                depth = r.render().copy()
            finally:
                r.disable_depth_rendering()
        return Frame(rgb=rgb, depth=depth, K=self.K.copy(), dist=self.dist.copy(), timestamp=float(self.data.time),
                     T_base_cam=T_base_cam, camera=self.name)

    def close(self) -> None:
        self._renderer.close()
