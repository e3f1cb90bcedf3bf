"""The real-camera path of the vision provider: configuration errors are one clear message."""

from types import SimpleNamespace

import numpy as np
import pytest

from bt_runtime.util.errors import UserError
from perception import provider


class ArmAtHome:
    def state(self):
        return SimpleNamespace(position=np.array([0.4, 0.0, 0.3]), orientation=np.array([1.0, 0, 0, 0]))


def test_bad_camera_matrix_names_the_variable(monkeypatch):
    monkeypatch.setenv("BT_RUNTIME_CAMERA_MATRIX", "500,500,x")
    with pytest.raises(UserError, match="BT_RUNTIME_CAMERA_MATRIX: expected 4 comma-separated numbers"):
        provider._real_camera("/no/such/video.avi", ArmAtHome())


def test_missing_camera_is_a_user_error(monkeypatch):
    monkeypatch.setenv("BT_RUNTIME_CAMERA_MATRIX", "500,500,319.5,239.5")
    with pytest.raises(UserError, match="cannot open camera '/no/such/video.avi'"):
        provider._real_camera("/no/such/video.avi", ArmAtHome())


def test_hand_eye_without_the_wrist_camera_is_refused(monkeypatch, tmp_path):
    config = tmp_path / "hand_eye.yaml"
    camera = "    parent: tcp\n    translation: [0.07, 0.0, -0.11]\n    quaternion: [0.0, 0.0, 0.0, 1.0]\n"
    config.write_text(f"cameras:\n  left_cam:\n{camera}  right_cam:\n{camera}")
    monkeypatch.setenv("BT_RUNTIME_HAND_EYE", str(config))
    monkeypatch.setenv("BT_RUNTIME_CAMERA_MATRIX", "500,500,319.5,239.5")
    with pytest.raises(UserError, match="no 'wrist_cam' entry for the wrist camera \\(entries: left_cam, right_cam\\)"):
        provider._real_camera("/no/such/video.avi", ArmAtHome())
