"""`serve vision`'s loop on a rendered scene: the wrist pose from the bus's state messages, nothing published
while that state is missing or stale; the command's errors."""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.bus import messages
from bt_runtime.bus.session import Bus, LocalBus
from bt_runtime.cli.main import build_parser
from bt_runtime.util.errors import UserError
from perception import CameraSource, VisionService, invert, make_T
from perception.serve import WristPose, camera_pose_fn, serve_camera, wrist_extrinsics
from perception.synthetic import MarkerScene, look_at
from tests.bus.bus_fakes import free_port, loopback


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class PosedCamera(CameraSource):
    """The scene's camera placed by `pose_fn`, as serve vision places a real camera."""

    name = "posed"

    def __init__(self, scene: MarkerScene, pose_fn, clock: Clock):
        super().__init__(pose_fn, clock)
        self.scene, self.reads = scene, 0

    def read(self):
        frame = self.scene.camera.read()
        frame.T_base_cam, frame.camera = self.T_base_cam(), self.name
        self.reads += 1
        return frame


def state_message(T_base_tcp: np.ndarray) -> dict:
    return messages.message("state", time=0.0, joints=[0.0] * 6, position=T_base_tcp[:3, 3].tolist(),
                            orientation=Rotation.from_matrix(T_base_tcp[:3, :3]).as_quat().tolist(), gripper=850.0,
                            moving=False)


@pytest.fixture()
def rig():
    """A red cube's top tag at (0.35, -0.10, 0.04) in the base frame, the camera 0.4 m above it looking down
    from 10 degrees off; the state message that puts the wrist where that camera is."""
    scene = MarkerScene([(1, 0.03)])
    scene.place_tag(0, make_T([0.35, -0.10, 0.04], Rotation.from_euler("z", 20, degrees=True)))
    T_base_cam = look_at([0.35, -0.10, 0.04], 0.4, 10, 30)
    scene.place_camera(T_base_cam)
    extrinsics = wrist_extrinsics()
    bus, clock = LocalBus(), Clock()
    wrist = WristPose(bus, max_age=0.2, clock=clock)
    camera = PosedCamera(scene, camera_pose_fn(extrinsics, wrist), clock)
    service = VisionService(camera)
    published: list[dict] = []
    bus.subscribe(bus.keys.vision_objects, published.append, kind="objects")
    yield SimpleNamespace(bus=bus, clock=clock, wrist=wrist, camera=camera, service=service, published=published,
                          state=state_message(T_base_cam @ invert(extrinsics.T_parent_cam)))
    scene.close()


def frames(n: int, clock: Clock, before=lambda i: None):
    """should_stop for serve_camera: stop after n frames, advancing the clock 0.1 s and calling before(i)."""
    count = iter(range(n + 1))

    def should_stop() -> bool:
        i = next(count)
        clock.t += 0.1
        before(i)
        return i == n
    return should_stop


def test_objects_are_placed_through_the_wrist_pose_from_the_state_messages(rig):
    def fresh_state(_):
        rig.bus.put(rig.bus.keys.state, rig.state)
    sent = serve_camera(rig.service, rig.bus, 100.0, should_stop=frames(3, rig.clock, fresh_state))
    assert sent == 3 and len(rig.published) == 3 and rig.camera.reads == 3
    (red,) = rig.published[-1]["objects"]
    assert rig.published[-1]["frame"] == "base" and red["name"] == "red_cube"
    assert np.linalg.norm(np.array(red["position"]) - [0.35, -0.10, 0.02]) < 2e-3  # the cube's centre
    assert np.degrees(red["yaw"]) == pytest.approx(20.0, abs=1.0)


def test_no_objects_while_the_robot_state_is_missing_or_stale(rig, caplog):
    def serve(n, before=lambda i: None):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="perception.serve"):
            serve_camera(rig.service, rig.bus, 100.0, problem=lambda: rig.wrist.problem,
                         should_stop=frames(n, rig.clock, before))

    serve(2)
    assert rig.published == [] and rig.camera.reads == 2  # frames are still read: no old frames queue up
    assert "no objects published: no robot state on cobot/xarm6/state yet (is the driver running?)" in caplog.text

    rig.bus.put(rig.bus.keys.state, rig.state)
    rig.clock.t += 0.2  # the state is 0.3 s old at the first of the next frames
    serve(3)
    assert rig.published == [] and rig.camera.reads == 5
    assert "the robot state on cobot/xarm6/state is 0.30 s old (driver silent?)" in caplog.text
    assert caplog.text.count("no objects published") == 1  # the same problem is not repeated every frame

    serve(3, lambda i: i and rig.bus.put(rig.bus.keys.state, rig.state))  # stale for the first frame only
    assert len(rig.published) == 2 and "camera pose known again: publishing objects" in caplog.text


def parse(*argv: str) -> argparse.Namespace:
    """`argv` parsed by the CLI with every part's commands (serve driver and vision come from the plugins)."""
    return build_parser().parse_args(argv)


@pytest.mark.parametrize("argv, message", [
    (["serve", "vision", "--camera", "opencv", "--no-multicast"], "--camera-matrix FX,FY,CX,CY is required"),
    (["serve", "vision", "--camera", "opencv", "--camera-matrix", "600,600", "--no-multicast"],
     "--camera-matrix: expected 4 comma-separated numbers, got '600,600'"),
    (["serve", "vision", "--camera", "realsense", "--no-multicast"], "RealSense"),
    (["serve", "vision", "--camera", "opencv", "--rate", "0"], "--rate must be above 0 and at most 100 Hz"),
    (["serve", "vision", "--camera", "opencv", "--camera-name", "scene_cam"], "no camera 'scene_cam'; cameras: wrist_cam"),
    (["serve", "driver", "--robot", "xarm", "--ip", "10.0.0.9", "--vision"], "--vision: only with --robot sim"),
    (["serve", "driver", "--robot", "sim", "--vision", "--vision-rate", "-1"], "--vision-rate must be above 0"),
])
def test_serve_vision_and_driver_vision_refuse_bad_options(argv, message):
    args = parse(*argv)
    with pytest.raises(UserError, match=message.replace("(", r"\(").replace(")", r"\)")):
        args.func(args)


@pytest.mark.slow
def test_serve_vision_without_a_camera_exits_2_saying_so():
    proc = subprocess.run([sys.executable, "-m", "bt_runtime", "serve", "vision", "--camera", "opencv", "--device",
                           "/dev/no-such-camera", "--camera-matrix", "600,600,319.5,239.5", "--no-multicast",
                           "--listen", f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2, proc.stderr
    assert "error: cannot open camera '/dev/no-such-camera' with cv2.VideoCapture" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_serve_vision_process_publishes_once_the_driver_state_arrives(tmp_path, rig):
    """A video file stands in for the camera (cv2.VideoCapture reads both); the test plays the driver."""
    video = str(tmp_path / "wrist.avi")
    writer = cv2.VideoWriter(video, cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
    frame = rig.camera.read()
    for _ in range(40):
        writer.write(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
    writer.release()
    fx, fy, cx, cy = frame.K[0, 0], frame.K[1, 1], frame.K[0, 2], frame.K[1, 2]
    port = free_port()
    with Bus(loopback(listen=[port])) as bus:
        got: list[dict] = []
        bus.subscribe(bus.keys.vision_objects, got.append, kind="objects")
        proc = subprocess.Popen([sys.executable, "-m", "bt_runtime", "serve", "vision", "--camera", "opencv",
                                 "--device", video, "--camera-matrix", f"{fx},{fy},{cx},{cy}", "--rate", "20",
                                 "--no-multicast", "--connect", f"tcp/127.0.0.1:{port}"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert "serving on cobot/xarm6/vision/objects at 20 Hz" in proc.stdout.readline(), proc.stderr.read()
        time.sleep(0.5)  # frames without a driver: read and dropped
        assert got == []
        end = time.monotonic() + 20
        while proc.poll() is None and time.monotonic() < end:  # the driver's state at 50 Hz until the video ends
            bus.put(bus.keys.state, rig.state)
            time.sleep(0.02)
        if proc.poll() is None:
            proc.kill()
        err = proc.communicate()[1]
    assert "no objects published: no robot state on cobot/xarm6/state yet" in err
    assert "camera pose known again: publishing objects" in err
    assert proc.returncode == 2 and "delivered no frame (unplugged or end of stream)" in err  # the video's end
    assert 5 <= len(got) < 40, len(got)
    (red,) = got[-1]["objects"]
    assert np.linalg.norm(np.array(red["position"]) - [0.35, -0.10, 0.02]) < 3e-3
