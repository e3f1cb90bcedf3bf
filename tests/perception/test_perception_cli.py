"""`bt-runtime detect`: the command's output and its errors."""

import argparse
import json

import cv2
import pytest

from bt_runtime.util.errors import UserError
from perception import make_T
from perception.cli import register
from perception.synthetic import MarkerScene, look_at


def run(argv):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    scene = MarkerScene([(1, 0.03), (42, 0.03)], depth=False)
    scene.place_tag(0, make_T([0, 0, 0]))
    scene.place_tag(1, make_T([0.05, 0, 0]))
    scene.place_camera(look_at([0.025, 0, 0], 0.4, 10))
    path = tmp_path_factory.mktemp("img") / "scene.png"
    cv2.imwrite(str(path), cv2.cvtColor(scene.render().rgb, cv2.COLOR_RGB2BGR))
    scene.close()
    return path


def test_detect_prints_poses_and_saves_debug(image, tmp_path, capsys):
    out = tmp_path / "debug.png"
    assert run(["detect", str(image), "--fovy", "45", "--debug", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    by_id = {m["id"]: m for m in doc["markers"]}
    assert by_id[1]["name"] == "red_cube" and by_id[1]["T_cam_tag"][2][3] == pytest.approx(0.4, abs=0.005)
    assert by_id[42]["T_cam_tag"] is None
    assert cv2.imread(str(out)).shape == (480, 640, 3)
    assert run(["detect", str(image), "--camera-matrix", "579.4,579.4,319.5,239.5"]) == 0
    text = capsys.readouterr().out
    assert "tag 1 (red_cube): t_cam" in text and "tag 42: not in the glossary" in text


def test_detect_errors(image, tmp_path, capsys):
    with pytest.raises(UserError, match="cannot read image"):
        run(["detect", str(tmp_path / "nope.png"), "--fovy", "45"])
    with pytest.raises(UserError, match="--camera-matrix: expected 4"):
        run(["detect", str(image), "--camera-matrix", "1,2,3"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: {cube: {tag_id: 1}}\n")
    with pytest.raises(UserError, match="bad.yaml: objects.cube: missing field"):
        run(["detect", str(image), "--fovy", "45", "--glossary", str(bad)])
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), 255 * cv2.imread(str(image)) * 0 + 128)
    assert run(["detect", str(blank), "--fovy", "45"]) == 1
    assert "no markers found" in capsys.readouterr().out
