"""The frame chain T_base_tag = T_base_ee @ T_ee_cam @ T_cam_tag against transforms built by hand."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.util.errors import UserError
from perception import chain, detect_markers, invert, load_hand_eye, make_T, pose_of
from perception.camera import parse_camera_matrix
from perception.mujoco_camera import MujocoCamera
from perception.synthetic import marker_texture

XML = """<mujoco><asset><texture name="t" type="2d" file="{png}"/><material name="m" texture="t"/></asset>
<visual><global offwidth="640" offheight="480"/><quality shadowsize="0"/></visual>
<worldbody><light pos="0 0 3" dir="0 0 -1" directional="true"/>
  <body name="tag" pos="0.45 0.1 0.0" euler="0 0 25"><geom type="box" size="{h} {h} 0.0005" pos="0 0 -0.0005"
    material="m"/></body>
  <body name="tcp" mocap="true" pos="0.4 0.1 0.45" quat="0 1 0 0">
    <camera name="wrist_cam" pos="0.07 0 -0.11" quat="0 1 0 0" fovy="50"/>
  </body>
</worldbody></mujoco>"""


def test_hand_eye_file_is_the_fixed_wrist_extrinsics():
    wrist = load_hand_eye()["wrist_cam"]
    assert wrist.parent == "tcp"
    assert np.allclose(wrist.T_parent_cam, make_T([0.07, 0.0, -0.11]))


def test_chain_matches_mujoco_and_hand_built_transforms(tmp_path):
    import cv2

    img, scale = marker_texture(4)
    cv2.imwrite(str(tmp_path / "m.png"), img)
    model = mujoco.MjModel.from_xml_string(XML.format(png=tmp_path / "m.png", h=0.03 * scale / 2))
    data = mujoco.MjData(model)
    # TCP pointing down (180 deg about x), then tilted and turned a little.
    R_tcp = Rotation.from_euler("zyx", [30, 15, -10], degrees=True) * Rotation.from_euler("x", 180, degrees=True)
    x, y, z, w = R_tcp.as_quat()
    data.mocap_pos[0], data.mocap_quat[0] = [0.38, 0.12, 0.42], [w, x, y, z]
    mujoco.mj_forward(model, data)
    T_base_tcp = make_T([0.38, 0.12, 0.42], R_tcp)

    extrinsics = load_hand_eye()["wrist_cam"]
    cam = MujocoCamera(model, data, "wrist_cam", 640, 480, T_base_cam_fn=extrinsics.camera_pose_fn(lambda: T_base_tcp))
    frame = cam.read()
    # By hand: the camera is 0.07 m along TCP x and 0.11 m back along the approach axis, same axes.
    T_by_hand = np.eye(4)
    T_by_hand[:3, :3] = R_tcp.as_matrix()
    T_by_hand[:3, 3] = np.array([0.38, 0.12, 0.42]) + R_tcp.apply([0.07, 0.0, -0.11])
    assert np.allclose(frame.T_base_cam, T_by_hand, atol=1e-12)
    # MuJoCo's own camera pose, in the OpenCV optical frame, is the same.
    assert np.allclose(MujocoCamera(model, data, "wrist_cam", 640, 480).read().T_base_cam, T_by_hand, atol=1e-9)

    marker = detect_markers(frame.rgb, frame.K, frame.dist, 0.03, depth=frame.depth)[0]
    T_base_tag = chain(T_base_tcp, extrinsics.T_parent_cam, marker.T_cam_tag)
    truth = make_T([0.45, 0.1, 0.0], Rotation.from_euler("z", 25, degrees=True))
    assert np.linalg.norm(T_base_tag[:3, 3] - truth[:3, 3]) < 1.5e-3
    assert Rotation.from_matrix(T_base_tag[:3, :3].T @ truth[:3, :3]).magnitude() < np.radians(0.5)


def test_transform_helpers():
    T = make_T([1, 2, 3], Rotation.from_rotvec([0.3, -0.2, 0.9]))
    assert np.allclose(invert(T) @ T, np.eye(4))
    p, q = pose_of(T)
    assert np.allclose(make_T(p, q), T)
    assert np.allclose(chain(T, invert(T), T), T)


def test_hand_eye_files_that_cannot_be_right_are_refused(tmp_path):
    """Red-team C6, C7: a NaN or 1e308 translation was accepted, invalid UTF-8 was a traceback."""
    path = tmp_path / "h.yaml"
    for translation in ("[.nan, 0, 0]", "[1e+308, 1e+308, 1e+308]", "[0, 0, 11.0]"):
        path.write_text(f"cameras:\n  wrist_cam: {{parent: tcp, translation: {translation}}}\n")
        with pytest.raises(UserError, match="cameras.wrist_cam.translation: must be finite and within 10 m"):
            load_hand_eye(path)
    path.write_bytes(b"\xff\xfecameras: {}")
    with pytest.raises(UserError, match="h.yaml:1:1: cannot read file: 'utf-8' codec"):
        load_hand_eye(path)


@pytest.mark.parametrize("text", ["nan,nan,nan,nan", "0,0,0,0", "-600,-600,320,240", "inf,1,1,1", "600,600,-1,240"])
def test_camera_intrinsics_that_cannot_be_right_are_refused(text):
    """Red-team C9, C10: NaN or zero intrinsics crashed LocateObject; negative ones mirrored the poses."""
    with pytest.raises(UserError, match="BT_RUNTIME_CAMERA_MATRIX: the focal lengths FX, FY must be positive"):
        parse_camera_matrix(text, "BT_RUNTIME_CAMERA_MATRIX")
    np.testing.assert_allclose(parse_camera_matrix("600,610,320,240")[:2], [[600, 0, 320], [0, 610, 240]])
