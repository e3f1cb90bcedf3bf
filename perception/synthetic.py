"""Rendered marker scenes with exact ground truth (MuJoCo), for tests and the benchmark.

Each tag is a thin box whose top face carries an OpenCV-generated marker with a one-cell white margin;
the face lies in the body's xy plane with the marker frame equal to the body frame. The camera sits on a
mocap body, placed by its OpenCV optical frame.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import mujoco
import numpy as np

from .frames import R_MJCAM_CVCAM, invert, make_T
from .markers import aruco_dictionary
from .mujoco_camera import MujocoCamera

_CELL_PX = 40


def marker_texture(tag_id: int, dictionary: str = "DICT_4X4_50", margin_cells: int = 1) -> tuple[np.ndarray, float]:
    """(grey image of the marker with a white margin, image side / marker side)."""
    d = aruco_dictionary(dictionary)
    side = (d.markerSize + 2) * _CELL_PX
    img = cv2.aruco.generateImageMarker(d, tag_id, side)
    pad = margin_cells * _CELL_PX
    img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return img, img.shape[0] / side


class MarkerScene:
    """Tags (id, marker side in m) and one camera `cam`; move them with `place_tag` and `place_camera`."""

    def __init__(self, tags: list[tuple[int, float]], width: int = 640, height: int = 480, fovy: float = 45.0,
                 depth: bool = True, dictionary: str = "DICT_4X4_50"):
        bodies, assets = [], []
        with tempfile.TemporaryDirectory() as tmp:  # MuJoCo reads textures while compiling
            for i, (tag_id, length) in enumerate(tags):
                img, scale = marker_texture(tag_id, dictionary)
                png = Path(tmp) / f"tag{i}.png"
                cv2.imwrite(str(png), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
                assets.append(f'<texture name="t{i}" type="2d" file="{png}"/><material name="m{i}" texture="t{i}"/>')
                h = length * scale / 2
                bodies.append(f'<body name="tag{i}" mocap="true" pos="{i} 0 0"><geom type="box" size="{h} {h} 0.0005" '
                              f'pos="0 0 -0.0005" material="m{i}" contype="0" conaffinity="0"/></body>')
            xml = f"""<mujoco><asset>{''.join(assets)}</asset>
              <visual><global offwidth="{width}" offheight="{height}"/><quality shadowsize="0"/></visual>
              <worldbody><light pos="0 0 3" dir="0 0 -1" directional="true"/>
                <geom type="plane" size="5 5 0.1" pos="0 0 -0.3" rgba="0.5 0.5 0.5 1" contype="0" conaffinity="0"/>
                {''.join(bodies)}
                <body name="cam_body" mocap="true" pos="0 0 1"><camera name="cam" fovy="{fovy}"/></body>
              </worldbody></mujoco>"""
            self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.tags = list(tags)
        self.camera = MujocoCamera(self.model, self.data, "cam", width, height, depth=depth)
        mujoco.mj_forward(self.model, self.data)

    def _set(self, mocap: int, T: np.ndarray) -> None:
        from scipy.spatial.transform import Rotation

        x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
        self.data.mocap_pos[mocap] = T[:3, 3]
        self.data.mocap_quat[mocap] = [w, x, y, z]
        mujoco.mj_forward(self.model, self.data)  # so that camera.read() sees the new poses too

    def place_tag(self, index: int, T_world_tag: np.ndarray) -> None:
        self._set(index, T_world_tag)

    def place_camera(self, T_world_cvcam: np.ndarray) -> None:
        """Put the camera's OpenCV optical frame at T_world_cvcam."""
        T = T_world_cvcam.copy()
        T[:3, :3] = T[:3, :3] @ R_MJCAM_CVCAM  # same turn both ways: diag(1,-1,-1) is its own inverse
        self._set(len(self.tags), T)

    def render(self):
        return self.camera.read()

    def T_world_tag(self, index: int) -> np.ndarray:
        """Ground truth from MuJoCo's kinematics."""
        return make_T(self.data.xpos[index + 1], self.data.xmat[index + 1].reshape(3, 3))

    def T_cam_tag(self, index: int) -> np.ndarray:
        """True marker pose in the OpenCV camera frame (world poses straight from MuJoCo's data)."""
        cam = self.model.camera("cam").id
        T_world_cam = make_T(self.data.cam_xpos[cam], self.data.cam_xmat[cam].reshape(3, 3) @ R_MJCAM_CVCAM)
        return invert(T_world_cam) @ self.T_world_tag(index)

    def close(self) -> None:
        self.camera.close()


def look_at(target: np.ndarray, distance: float, tilt_deg: float, azimuth_deg: float = 0.0,
            roll_deg: float = 0.0) -> np.ndarray:
    """T_world_cvcam of a camera `distance` from `target`, its optical axis through it, `tilt_deg` off the
    world z axis (0: looking straight down), turned by `roll_deg` about its optical axis."""
    from scipy.spatial.transform import Rotation

    down = Rotation.from_euler("x", 180, degrees=True)  # optical z along world -z
    R = Rotation.from_euler("z", azimuth_deg, degrees=True) * Rotation.from_euler("y", tilt_deg, degrees=True) * down
    R = R * Rotation.from_euler("z", roll_deg, degrees=True)
    position = np.asarray(target, dtype=float) - distance * R.apply([0.0, 0.0, 1.0])
    return make_T(position, R)
