"""The vision service on rendered scenes: objects in the base frame, duplicates, unknown ids, staleness."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception import CameraError, VisionError, VisionService, load_glossary, make_T
from perception.markers import Marker, PoseSolution
from perception.objects import mean_yaw, wrap_yaw
from perception.synthetic import MarkerScene, look_at
from perception.tracks import ObjectTracker

CUBE_TOP = 0.04  # the tag on a 40 mm cube's top face, whose centre is 20 mm below it


@pytest.fixture()
def scene():
    s = MarkerScene([(1, 0.03), (1, 0.03), (2, 0.03), (42, 0.03)])
    for i in range(4):
        s.place_tag(i, make_T([5 + i, 0, 0]))
    s.place_camera(look_at([0.0, 0.0, 0.0], 0.45, 15, 20))
    yield s
    s.close()


def top_of_cube(x, y, yaw_deg):
    return make_T([x, y, CUBE_TOP], Rotation.from_euler("z", yaw_deg, degrees=True))


def test_objects_in_the_base_frame_with_listeners(scene):
    scene.place_tag(0, top_of_cube(0.02, -0.03, 100))  # red_cube; 100 deg is -80 for a cube
    scene.place_tag(2, top_of_cube(-0.04, 0.03, 10))  # green_cube
    scene.place_tag(3, make_T([0.05, 0.05, 0]))  # id 42: not in the glossary
    service = VisionService(scene.camera, load_glossary(), window=0.2)
    snapshots = []
    service.add_listener(snapshots.append)
    for _ in range(3):
        service.step()
        scene.data.time += 0.05
    red = service.locate("red_cube")
    assert np.linalg.norm(red.position - [0.02, -0.03, 0.02]) < 1.5e-3
    assert np.degrees(red.yaw) == pytest.approx(10.0, abs=0.5)
    assert red.observations == 3 and 0.8 < red.confidence <= 1.0
    green = service.locate("green_cube")
    assert np.linalg.norm(green.grasp_position - [-0.04, 0.03, 0.02]) < 1.5e-3
    assert service.visible("red_cube") and not service.visible("blue_cube")
    with pytest.raises(VisionError, match="blue_cube .tag 3. has not been seen"):
        service.locate("blue_cube")
    assert service.unknown_ids == [42]
    assert len(snapshots) == 3
    snap = json.loads(json.dumps(snapshots[-1]))
    assert {o["name"] for o in snap["objects"]} == {"red_cube", "green_cube"} and snap["unknown_ids"] == [42]


def test_one_id_at_two_places_is_flagged_not_averaged(scene):
    scene.place_tag(0, top_of_cube(0.03, 0.0, 0))
    scene.place_tag(1, top_of_cube(-0.03, 0.0, 0))
    service = VisionService(scene.camera)
    service.step()
    red = service.objects()[0]
    assert red.ambiguous and len(red.candidates) == 2
    xs = sorted(c[0] for c in red.candidates)
    assert xs == pytest.approx([-0.03, 0.03], abs=2e-3)
    with pytest.raises(VisionError, match="red_cube: tag 1 seen at 2 places"):
        service.locate("red_cube")
    assert not service.visible("red_cube")
    # The duplicate taken away: the next frame locates the cube again.
    scene.place_tag(1, make_T([9, 0, 0]))
    scene.data.time += 0.1
    service.step()
    assert np.linalg.norm(service.locate("red_cube").position - [0.03, 0.0, 0.02]) < 1.5e-3


def test_two_faces_of_one_cube_are_one_object(scene):
    scene.place_tag(0, top_of_cube(0.0, 0.0, 30))
    # A side face: 20 mm from the centre along the cube's x, tag normal along x, tag x horizontal.
    face = Rotation.from_matrix([[0, 0, 1], [1, 0, 0], [0, 1, 0]])  # columns: tag x = cube y, y = up, z = cube x
    side = Rotation.from_euler("z", 30, degrees=True) * face
    scene.place_tag(1, make_T(Rotation.from_euler("z", 30, degrees=True).apply([0.02, 0, 0]) + [0, 0, 0.02], side))
    scene.place_camera(look_at([0.0, 0.0, 0.02], 0.4, 40, 0))
    service = VisionService(scene.camera)
    markers = service.step()
    assert [m.id for m in markers].count(1) == 2
    red = service.locate("red_cube")
    assert not red.ambiguous
    assert np.linalg.norm(red.position - [0, 0, 0.02]) < 2e-3
    assert np.degrees(red.yaw) == pytest.approx(30, abs=1.0)


def test_staleness_and_debug_image(scene, tmp_path):
    scene.place_tag(0, top_of_cube(0.0, 0.0, 0))
    service = VisionService(scene.camera, max_age=0.5)
    with pytest.raises(VisionError, match="no frame processed yet"):
        service.save_debug(tmp_path / "none.png")
    service.step()
    scene.data.time += 0.4
    assert service.visible("red_cube")
    scene.data.time += 0.2
    assert not service.visible("red_cube") and service.visible("red_cube", max_age=1.0)
    with pytest.raises(VisionError, match="last seen 0.60 s ago"):
        service.locate("red_cube")
    assert len(service.objects(max_age=0.5)) == 0 and len(service.objects()) == 1
    path = service.save_debug(tmp_path / "debug.png")
    import cv2

    drawn = cv2.imread(str(path))
    assert drawn is not None and drawn.shape == (480, 640, 3)
    assert np.abs(drawn[:, :, ::-1].astype(int) - scene.camera.read().rgb).sum() > 0
    assert not list(tmp_path.glob(".*tmp"))


def test_frame_without_pose_is_an_error(scene):
    frame = scene.render()
    frame.T_base_cam = None
    with pytest.raises(VisionError, match="without its pose"):
        VisionService(scene.camera).process(frame)


def test_tracker_filters_and_a_single_outlier_neither_restarts_nor_moves_it():
    tracker = ObjectTracker(load_glossary(), window=1.0)

    def sighting(x):
        pose = PoseSolution(top_of_cube(x, 0.0, 0), 0.0)
        return [(Marker(3, np.zeros((4, 2)), solutions=[pose]), [pose])]

    for t, x in enumerate([0.100, 0.101, 0.140, 0.099, 0.100]):  # 0.140: 4 cm off for one frame, rejected
        tracker.update(sighting(x), np.eye(4), t * 0.1)
    blue = tracker.objects["blue_cube"]
    assert blue.observations == 4 and blue.position[0] == pytest.approx(0.1)
    for t, x in enumerate([0.100, 0.101, 0.115, 0.099, 0.100]):  # an outlier inside the gate: the median
        tracker.update(sighting(x), np.eye(4), 1.0 + t * 0.1)
    assert tracker.objects["blue_cube"].position[0] == pytest.approx(0.100)


def test_yaw_symmetry():
    assert np.degrees(wrap_yaw(np.radians(100), 90)) == pytest.approx(10)
    assert np.degrees(wrap_yaw(np.radians(-170), 360)) == pytest.approx(-170)
    # Circular mean across the wrap of a cube's 90 degrees: 44 and -44 average to 45 (= -45), not 0.
    assert abs(abs(np.degrees(mean_yaw(np.radians([44, -44]), 90))) - 45) < 1e-9


def test_missing_cameras_are_clear_errors(scene):
    from perception.mujoco_camera import MujocoCamera
    from perception.opencv_camera import OpenCVCamera

    with pytest.raises(CameraError, match="no camera 'nope'; cameras: cam"):
        MujocoCamera(scene.model, scene.data, "nope", 64, 48)
    with pytest.raises(CameraError, match="cannot open camera '/dev/video99'"):
        OpenCVCamera("/dev/video99", np.eye(3))


def test_a_measurement_is_made_on_the_first_frame_at_or_after_its_time_by_the_thread_that_processes_it(scene):
    import threading

    def process_elsewhere(frame):
        worker = threading.Thread(target=service.process, args=(frame,))
        worker.start()
        worker.join()

    service = VisionService(scene.camera)
    service.step()                                   # frame at t = 0, processed before the requests: not used
    early = service.measure(lambda frame: (frame.timestamp, threading.get_ident()), after=0.0)
    late = service.measure(lambda frame: frame.timestamp, after=0.1)
    failing = service.measure(lambda frame: 1 / 0, after=0.0)
    dropped = service.measure(lambda frame: pytest.fail("a cancelled request ran"), after=0.0)
    assert dropped.cancel() and not early.done()
    scene.data.time = 0.05
    process_elsewhere(scene.camera.read())
    timestamp, thread = early.result(timeout=0)
    assert timestamp == pytest.approx(0.05) and thread != threading.get_ident()
    assert not late.done()
    with pytest.raises(ZeroDivisionError):
        failing.result(timeout=0)
    scene.data.time = 0.1
    service.step()
    assert late.result(timeout=0) == pytest.approx(0.1)


def test_a_lockstep_service_measures_on_the_tick_thread_when_stepped_and_off_it_in_real_time(scene):
    import threading

    from perception.provider import LockstepVision

    service = LockstepVision(scene.camera, period=0.1)
    try:
        service.refresh()                                    # stepped: frame at t = 0, processed here
        now = service.measure(lambda frame: (frame.timestamp, threading.get_ident()), after=0.0)
        assert now.result(timeout=0) == (0.0, threading.get_ident())   # the frame just taken, at once
        off = service.measure(lambda frame: (frame.timestamp, threading.get_ident()), after=0.1)
        scene.data.time = 0.1
        service.refresh(background=True)                     # frame at t = 0.1, detected in a thread
        timestamp, thread = off.result(timeout=5)
        assert timestamp == pytest.approx(0.1) and thread != threading.get_ident()
        service.refresh(background=True)                     # same time: no new frame
        waiting = service.measure(lambda frame: frame.timestamp, after=0.1)
        assert not waiting.done()                            # not run on the tick thread on the old frame
        scene.data.time = 0.2
        service.refresh(background=True)
        assert waiting.result(timeout=5) == pytest.approx(0.2)
    finally:
        service.close()


def test_in_real_time_the_frame_is_rendered_off_the_tick_thread_from_the_state_captured_on_it(scene):
    """The tick thread only copies the simulation's state; the render, from that copy, happens in the
    detector's thread and gives the image a render on the tick thread gives, even once the simulation
    has moved on."""
    import threading

    from perception.provider import LockstepVision

    camera = scene.camera
    rendered_on = []
    develop = camera.develop
    camera.develop = lambda capture: rendered_on.append(threading.get_ident()) or develop(capture)
    service = LockstepVision(camera, period=0.1)
    try:
        here = camera.read()
        seen = service.measure(lambda frame: frame, after=0.0)
        service.refresh(background=True)
        scene.data.time = 5.0   # the simulation moves on before the frame is rendered
        frame = seen.result(timeout=5)
        assert rendered_on and threading.get_ident() not in rendered_on
        assert frame.timestamp == 0.0 and np.array_equal(frame.rgb, here.rgb)
        assert np.array_equal(frame.depth, here.depth)
    finally:
        service.close()
        del camera.develop
