"""A camera of any MuJoCo model, rendered offscreen (MUJOCO_GL=egl renders on the CPU here)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .camera import CameraError, CameraSource, Frame, intrinsics_from_fovy
from .frames import R_MJCAM_CVCAM, invert, make_T


def mount_camera(model: mujoco.MjModel, camera_name: str, site: str, T_site_cam: np.ndarray) -> None:
    """Mount a MuJoCo camera (on the body that carries `site`) so that its OpenCV optical frame is
    `T_site_cam` in the site's frame: the simulated camera then sits where a hand-eye file says (times
    any error the caller applies). The camera's pose follows at the next kinematics pass (mj_forward)."""
    cam, st = model.camera(camera_name), model.site(site)
    if model.cam_bodyid[cam.id] != model.site_bodyid[st.id]:
        raise CameraError(f"camera '{camera_name}' and site '{site}' are on different bodies")
    T_body_site = make_T(model.site_pos[st.id], Rotation.from_quat(model.site_quat[st.id], scalar_first=True))
    T_body_cam = T_body_site @ T_site_cam
    model.cam_pos[cam.id] = T_body_cam[:3, 3]
    model.cam_quat[cam.id] = Rotation.from_matrix(T_body_cam[:3, :3] @ R_MJCAM_CVCAM).as_quat(scalar_first=True)


def camera_in_site(model: mujoco.MjModel, camera_name: str, site: str) -> np.ndarray:
    """T_site_cam (OpenCV optical frame) of a MuJoCo camera as the model mounts it."""
    cam, st = model.camera(camera_name), model.site(site)
    T_body_site = make_T(model.site_pos[st.id], Rotation.from_quat(model.site_quat[st.id], scalar_first=True))
    R = Rotation.from_quat(model.cam_quat[cam.id], scalar_first=True).as_matrix() @ R_MJCAM_CVCAM
    return invert(T_body_site) @ make_T(model.cam_pos[cam.id], R)


@dataclass(frozen=True)
class Capture:
    """What `MujocoCamera.capture` kept of one moment: the simulation's state, the camera pose, the time."""

    data: mujoco.MjData
    T_base_cam: np.ndarray | None
    timestamp: float


class MujocoCamera(CameraSource):
    """Renders `camera_name` of (model, data) as it is now; the caller steps the simulation.

    T_base_cam defaults to the camera's world pose turned into the OpenCV optical frame (the world frame
    taken as the base frame); pass `T_base_cam_fn` to use another chain, e.g. the arm's TCP pose times the
    hand-eye extrinsics. Timestamps are simulation time (`data.time`). `depth=False` skips the second
    (depth) render pass. The frames carry the camera matrix the model renders with, or `believed_K` (a
    calibration error: `believed_K(K)` of the true K).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera_name: str, width: int = 640,
                 height: int = 480, T_base_cam_fn: Callable[[], np.ndarray] | None = None, *, depth: bool = True,
                 believed_K: Callable[[np.ndarray], np.ndarray] | None = None):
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
        if believed_K is not None:
            self.K = np.asarray(believed_K(self.K), dtype=float)
        self.dist = np.zeros(5)
        self._local = threading.local()   # develop's renderer per thread
        self._render()   # the first render of a context takes ~5 times a later one's CPU: not in a tick

    def _world_pose(self) -> np.ndarray:
        R = self.data.cam_xmat[self._cam_id].reshape(3, 3) @ R_MJCAM_CVCAM
        return make_T(self.data.cam_xpos[self._cam_id], R)

    def read(self) -> Frame:
        T_base_cam = self.T_base_cam()
        rgb, depth = self._render()
        return Frame(rgb=rgb, depth=depth, K=self.K.copy(), dist=self.dist.copy(), timestamp=float(self.data.time),
                     T_base_cam=T_base_cam, camera=self.name)

    def capture(self) -> Capture:
        """The simulation's state and the camera's pose now, to be rendered later by `develop` on another
        thread (while the caller steps the simulation on): a copy of the MjData, a fraction of a render."""
        copy = mujoco.MjData(self.model)
        mujoco.mj_copyData(copy, self.model, self.data)
        return Capture(copy, self.T_base_cam(), float(self.data.time))

    def develop(self, capture: Capture) -> Frame:
        """The Frame of a `capture`, rendered with a renderer of the calling thread's own (an OpenGL context is
        current in one thread only), made at its first call there."""
        renderer = getattr(self._local, "renderer", None)
        if renderer is None:
            renderer = self._local.renderer = mujoco.Renderer(self.model, self.height, self.width)
        rgb, depth = self._render(renderer, capture.data)
        return Frame(rgb=rgb, depth=depth, K=self.K.copy(), dist=self.dist.copy(), timestamp=capture.timestamp,
                     T_base_cam=capture.T_base_cam, camera=self.name)

    def _render(self, renderer: mujoco.Renderer | None = None,
                data: mujoco.MjData | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """The camera's image and depth (None without `depth`) of `data` (the simulation as it is now)."""
        r = renderer or self._renderer
        r.update_scene(self.data if data is None else data, camera=self._cam_id)
        rgb = r.render().copy()
        depth = None
        if self.depth:
            r.enable_depth_rendering()
            try:
                depth = r.render().copy()
            finally:
                r.disable_depth_rendering()
        return rgb, depth

    def close(self) -> None:
        """Close the renderer of `read` (those of `develop`: `close_local`, on their threads)."""
        self._renderer.close()

    def close_local(self) -> None:
        """Close the calling thread's renderer made by `develop`, if any (on that thread)."""
        renderer = getattr(self._local, "renderer", None)
        if renderer is not None:
            renderer.close()
            self._local.renderer = None
