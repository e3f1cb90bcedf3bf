"""Object tracks on rendered frames (real ArUco detection and IPPE): a mirrored or outlying sighting does not
move an object, a real move does after `confirm` sightings, an object moving with the camera is followed,
and a new object's first sighting takes the solution that stands upright."""

import logging
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception import VisionService, load_glossary, make_T
from perception.markers import Marker, MarkerNoise, PoseSolution, detect_markers
from perception.objects import observe
from perception.synthetic import MarkerScene, look_at
from perception.tracks import ObjectTracker, orientation_distance

GLOSSARY = load_glossary()
CUBE = GLOSSARY.get("red_cube")
TOP = make_T([0.0, 0.0, CUBE.height], Rotation.from_euler("z", 20, degrees=True))   # the tag on the cube's top
TRUTH = observe(CUBE, TOP, 0.0, 0.0)
FAR = look_at([0.0, 0.0, CUBE.height], 0.6, 20, 30)   # a 30 mm tag at 0.6 m, 20 deg off head-on


@pytest.fixture(params=[True])
def scene(request):
    s = MarkerScene([(CUBE.tag_id, CUBE.marker_size)], depth=request.param)
    s.place_tag(0, TOP)
    s.place_camera(FAR)
    yield s
    s.close()


def orientation_error(T_base_tag) -> float:
    return orientation_distance(observe(CUBE, T_base_tag, 0.0, 0.0).rotation, TRUTH.rotation, CUBE).item()


def step(service, scene, dt=0.1):
    scene.data.time += dt
    return service.step()


@pytest.mark.parametrize("scene", [False], indirect=True)
def test_a_mirrored_sighting_that_wins_on_reprojection_keeps_the_track(scene, caplog):
    """Half a pixel of corner noise on a small, distant tag: in some frames IPPE's other solution, the tag
    mirrored and tilted tens of degrees, fits the pixels best; the track keeps the true one. Without depth,
    which settles it (test_perception_markers.py), as with a camera that has none."""
    service = VisionService(scene.camera, GLOSSARY, noise=MarkerNoise(corner_px=0.5, seed=4))
    mirrored = 0
    with caplog.at_level(logging.INFO, logger="perception.tracks"):
        for _ in range(30):
            (marker,) = step(service, scene)
            decision = service.tracker.decisions["red_cube"]
            if decision.timestamp != scene.data.time:
                continue   # dropped: its depth disagrees with both solutions
            own = [s.T_cam_tag is marker.T_cam_tag for s in marker.solutions].index(True)
            other = marker.solutions[1 - own]
            if orientation_error(FAR @ marker.T_cam_tag) > 25 and orientation_error(FAR @ other.T_cam_tag) < 15:
                mirrored += 1   # the marker's own choice is the mirror, the other solution the tag as it is
                assert decision.verdict == "accepted" and decision.sighting.solution == 2 - own
            cube = service.locate("red_cube")
            # without depth, the distance (here mostly height) of a 30 mm tag at 0.6 m varies by a centimetre
            assert cube.tilt < 10 and np.linalg.norm(cube.position[:2] - TRUTH.position[:2]) < 0.01
            assert abs(cube.position[2] - TRUTH.position[2]) < 0.02
            assert decision.verdict != "moved"
    assert mirrored >= 3   # the case this test is about did happen
    assert "solution 2" in caplog.text and "rests where the track has it" in caplog.text


def test_an_outlier_10_cm_off_for_one_frame_is_rejected_and_logged(scene, caplog):
    service = VisionService(scene.camera, GLOSSARY)
    for _ in range(3):
        step(service, scene)
    before = service.locate("red_cube").position.copy()
    scene.place_tag(0, make_T([0.10, 0, 0]) @ TOP)
    with caplog.at_level(logging.INFO, logger="perception.tracks"):
        step(service, scene)
    decision = service.tracker.decisions["red_cube"]
    assert decision.verdict == "rejected"
    assert np.linalg.norm(decision.sighting.observation.position - (TRUTH.position + [0.10, 0, 0])) < 0.005
    # which solution, where (the rejected pose), the reprojection errors, why
    assert re.search(r"rejected tag 1 solution \d \(\d\.\d\d px\) at \[0\.1\d*, -?0\.0\d*, 0\.0\d*\] tilted \d+ deg, "
                     r"errors \d\.\d\d(, \d\.\d\d)? px: 100 mm, \d+ deg from the track", caplog.text), caplog.text
    assert "1 of 3 sightings there to move it" in caplog.text
    assert np.allclose(service.tracker.objects["red_cube"].position, before)
    scene.place_tag(0, TOP)
    step(service, scene)
    assert service.tracker.decisions["red_cube"].verdict == "accepted"
    assert np.linalg.norm(service.locate("red_cube").position - TRUTH.position) < 0.003


def test_a_real_move_is_followed_after_confirm_sightings(scene):
    service = VisionService(scene.camera, GLOSSARY)
    for _ in range(3):
        step(service, scene)
    moved = make_T([0.10, -0.05, 0]) @ TOP @ make_T([0, 0, 0], Rotation.from_euler("z", 30, degrees=True))
    scene.place_tag(0, moved)
    verdicts = []
    for _ in range(service.tracker.confirm):
        step(service, scene)
        verdicts.append(service.tracker.decisions["red_cube"].verdict)
    assert verdicts == ["rejected"] * (service.tracker.confirm - 1) + ["moved"]
    cube = service.locate("red_cube")
    assert np.linalg.norm(cube.position - observe(CUBE, moved, 0.0, 0.0).position) < 0.003
    assert np.degrees(cube.yaw) == pytest.approx(50 - 90, abs=1.0)   # 20 + 30 deg, folded by the cube's 90


def test_an_object_moving_with_the_camera_is_followed_and_stays_where_it_is_put(scene):
    """Picked up (camera and tag move together, as an object in the gripper under the wrist camera), then
    put down and left (the tag stays, the camera moves on)."""
    service = VisionService(scene.camera, GLOSSARY)
    near = look_at([0.0, 0.0, CUBE.height], 0.35, 15, 30)
    scene.place_camera(near)
    for _ in range(3):
        step(service, scene)
    verdicts, errors = [], []
    for k in range(1, 9):   # lifted and carried: 3 cm up and 3 cm along x per frame, turning 3 deg
        carry = make_T([0.03 * k, 0.0, 0.03 * k], Rotation.from_euler("z", 3 * k, degrees=True))
        scene.place_tag(0, carry @ TOP)
        scene.place_camera(carry @ near)
        step(service, scene)
        verdicts.append(service.tracker.decisions["red_cube"].verdict)
        errors.append(np.linalg.norm(service.tracker.objects["red_cube"].position
                                     - observe(CUBE, carry @ TOP, 0.0, 0.0).position))
    confirm = service.tracker.confirm
    assert verdicts == ["rejected"] * (confirm - 1) + ["moved"] + ["carried"] * (8 - confirm)
    assert max(errors[confirm - 1:]) < 0.003
    put = carry @ TOP
    for k in range(1, 5):   # let go: the camera backs off and turns away, the cube stays
        scene.place_camera(carry @ look_at([0.0, 0.0, CUBE.height], 0.35 + 0.1 * k, 15 + 8 * k, 30 + 15 * k))
        step(service, scene)
        assert service.tracker.decisions["red_cube"].verdict == "accepted"
    assert np.linalg.norm(service.locate("red_cube").position - observe(CUBE, put, 0.0, 0.0).position) < 0.003


@pytest.mark.parametrize("scene", [False], indirect=True)   # with depth, the mirror never wins (test_perception_markers.py)
def test_a_new_objects_first_sighting_takes_the_upright_solution(scene):
    frame = scene.render()
    for seed in range(100):   # noise under which the best reprojection error is the mirror, tilted
        (marker,) = detect_markers(frame.rgb, frame.K, frame.dist, CUBE.marker_size, depth=frame.depth,
                                   noise=MarkerNoise(corner_px=0.5, seed=seed))
        if orientation_error(frame.T_base_cam @ marker.T_cam_tag) > 25 and len(marker.plausible()) == 2:
            break
    else:
        pytest.fail("no noise draw made the mirror win")
    service = VisionService(scene.camera, GLOSSARY, noise=MarkerNoise(corner_px=0.5, seed=seed))
    service.process(frame)
    decision = service.tracker.decisions["red_cube"]
    assert decision.verdict == "new" and decision.sighting.solution == 2 and "upright" in decision.why
    assert service.locate("red_cube").tilt < 15
    assert orientation_error(frame.T_base_cam @ marker.solutions[1].T_cam_tag) < 20


def test_gates_must_be_positive():
    with pytest.raises(ValueError, match="gate_position > 0"):
        ObjectTracker(GLOSSARY, gate_position=0)


def hand_made(tag_id: int, T_base_tag: np.ndarray):
    """One marker with a single pose solution, in the base frame (camera at the base origin)."""
    pose = PoseSolution(T_base_tag, 0.1)
    return [(Marker(tag_id, np.zeros((4, 2)), solutions=[pose]), [pose])]


def test_a_round_objects_sides_agree_and_a_long_tag_offset_widens_the_position_gate():
    tracker = ObjectTracker(GLOSSARY)
    bottle = GLOSSARY.get("bottle_a")
    centre = np.array([0.4, 0.1, bottle.height / 2])
    for k, yaw in enumerate([0, 90, 180, 270, 0]):   # its four side tags, one after the other
        out = Rotation.from_euler("z", yaw, degrees=True)
        side = out * Rotation.from_matrix([[0, 0, 1], [1, 0, 0], [0, 1, 0]])   # tag z out along yaw, y up
        tracker.update(hand_made(bottle.tag_id, make_T(centre + out.apply([0.03, 0, 0]), side)), np.eye(4), 0.1 * k)
        assert tracker.decisions["bottle_a"].verdict == ("new" if k == 0 else "accepted")
    assert np.linalg.norm(tracker.objects["bottle_a"].position - centre) < 1e-9
    basket = GLOSSARY.get("basket")
    assert tracker.position_gate(basket) == pytest.approx(0.03 + np.linalg.norm(basket.tag_offset) * np.sin(np.radians(20)))
    tab = make_T([0.5, 0.3, basket.height])
    for k, dx in enumerate([0.0, 0.05, 0.0, 0.10]):   # 5 cm off: within its 7 cm; 10 cm: not
        tracker.update(hand_made(basket.tag_id, make_T([dx, 0, 0]) @ tab), np.eye(4), 1.0 + 0.1 * k)
        assert tracker.decisions["basket"].verdict == ["new", "accepted", "accepted", "rejected"][k]


BASKET = GLOSSARY.get("basket")


def test_a_place_targets_tag_with_a_corner_off_takes_its_faces_plane_from_depth():
    """Level 2, seed 4013: a bottle's cap over a corner of the basket's tag put that corner 5 px off (6 here), and the
    corners alone tilted the basket 12 deg (its centre, 12 cm from the tag, 2 cm low): FreeSpot refused it.
    The depth image shows the face level; the track takes that plane."""
    tag = make_T([0.34, 0.28, 0.0804], Rotation.from_euler("z", 0.0))   # the tab's tag, facing up
    s = MarkerScene([(BASKET.tag_id, BASKET.marker_size)], depth=True)
    try:
        s.place_tag(0, tag)
        s.place_camera(look_at([0.34, 0.28, 0.0804], 0.55, 35, 60))
        frame = s.render()
    finally:
        s.close()

    def corner_off(corners):
        out = corners.copy()
        out[3, 1] += 6.0   # the corner under the cap
        return out

    (marker,) = detect_markers(frame.rgb, frame.K, frame.dist, BASKET.marker_size, depth=frame.depth, noise=corner_off)
    truth = observe(BASKET, tag, 0.0, 0.0)
    corners_only = min(observe(BASKET, frame.T_base_cam @ p.T_cam_tag, 0.0, 0.0).tilt for p in marker.plausible())
    assert corners_only > 10   # what FreeSpot refused
    tracker = ObjectTracker(GLOSSARY)
    tracker.update([(marker, marker.plausible())], frame.T_base_cam, 0.0)
    basket = tracker.objects["basket"]
    assert basket.tilt < 2 and np.linalg.norm(basket.position - truth.position) < 0.005
