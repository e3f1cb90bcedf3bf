"""Marker poses on MuJoCo renders against MuJoCo's ground truth."""

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception import detect_markers, load_glossary, make_T
from perception.markers import MarkerNoise, marker_points
from perception.objects import observe
from perception.synthetic import MarkerScene, look_at
from perception.tracks import orientation_distance

L = 0.03


def pose_error(T, truth):
    return (np.linalg.norm(T[:3, 3] - truth[:3, 3]) * 1000,
            np.degrees(Rotation.from_matrix(T[:3, :3].T @ truth[:3, :3]).magnitude()))


@pytest.fixture(scope="module")
def scene():
    s = MarkerScene([(1, L), (7, L)])
    yield s
    s.close()


def test_accuracy_over_distance_and_tilt(scene):
    rng = np.random.default_rng(3)
    scene.place_tag(1, make_T([5, 0, 0]))  # out of sight
    pos, rot = [], []
    for distance in (0.3, 0.45, 0.6, 0.7):
        for tilt in (0, 20, 40, 55):
            scene.place_tag(0, make_T([*rng.uniform(-0.03, 0.03, 2), 0], Rotation.from_euler("z", rng.uniform(0, 360),
                                                                                            degrees=True)))
            scene.place_camera(look_at([0, 0, 0], distance, tilt, rng.uniform(0, 360), rng.uniform(-20, 20)))
            frame = scene.render()
            markers = detect_markers(frame.rgb, frame.K, frame.dist, L, depth=frame.depth)
            assert [m.id for m in markers] == [1], (distance, tilt)
            e = pose_error(markers[0].T_cam_tag, scene.T_cam_tag(0))
            assert e[0] < 6.0 and e[1] < 2.0, (distance, tilt, e)
            assert markers[0].reprojection_error < 0.5
            pos.append(e[0])
            rot.append(e[1])
    assert np.median(pos) < 0.8 and np.median(rot) < 0.4, (np.median(pos), np.median(rot))


def test_edge_fit_beats_plain_subpix(scene):
    """The refinement is what makes the poses accurate: plain SUBPIX corners on the same renders are worse."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    subpix = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    ours, theirs = [], []
    scene.place_tag(0, make_T([0, 0, 0]))
    for distance, tilt in [(0.4, 10), (0.5, 30), (0.6, 45), (0.7, 20)]:
        scene.place_camera(look_at([0, 0, 0], distance, tilt, 30))
        frame = scene.render()
        truth = scene.T_cam_tag(0)
        ours.append(pose_error(detect_markers(frame.rgb, frame.K, None, L)[0].T_cam_tag, truth)[0])
        corners, _, _ = subpix.detectMarkers(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY))
        _, rvec, tvec = cv2.solvePnP(marker_points(L), corners[0].reshape(4, 2), frame.K, None,
                                     flags=cv2.SOLVEPNP_IPPE_SQUARE)
        theirs.append(pose_error(make_T(tvec.ravel(), cv2.Rodrigues(rvec)[0]), truth)[0])
    assert np.median(ours) < 0.5 * np.median(theirs)


def test_per_id_sizes_and_unknown_ids(scene):
    scene.place_tag(0, make_T([0, 0, 0]))
    scene.place_tag(1, make_T([0.06, 0, 0]))
    scene.place_camera(look_at([0.03, 0, 0], 0.4, 0))
    frame = scene.render()
    markers = {m.id: m for m in detect_markers(frame.rgb, frame.K, frame.dist, {1: L})}
    assert set(markers) == {1, 7}
    assert markers[7].T_cam_tag is None and markers[7].corners.shape == (4, 2)
    assert pose_error(markers[1].T_cam_tag, scene.T_cam_tag(0))[0] < 2.0
    # A wrong size scales the distance by the same factor.
    double = detect_markers(frame.rgb, frame.K, frame.dist, {1: 2 * L})
    z = [m.T_cam_tag[2, 3] for m in double if m.id == 1][0]
    assert z == pytest.approx(2 * markers[1].T_cam_tag[2, 3], rel=1e-6)


def test_depth_settles_the_planar_ambiguity(scene):
    """Given depth that agrees with the second IPPE solution, that solution is chosen; with true depth, the truth."""
    scene.place_tag(1, make_T([5, 0, 0]))
    scene.place_tag(0, make_T([0, 0, 0]))
    scene.place_camera(look_at([0, 0, 0], 0.7, 8, 40))
    frame = scene.render()
    corners = detect_markers(frame.rgb, frame.K, frame.dist, None)[0].corners
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(marker_points(L), corners, frame.K, frame.dist,
                                             flags=cv2.SOLVEPNP_IPPE_SQUARE)
    assert n == 2
    other = make_T(tvecs[1].ravel(), cv2.Rodrigues(rvecs[1])[0])
    # Depth of the plane of `other` at every pixel: z = d / (n . ray).
    h, w = frame.depth.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.linalg.inv(frame.K) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    normal = other[:3, 2]
    fake = (normal @ other[:3, 3] / (normal @ rays)).reshape(h, w).astype(np.float32)
    chosen = detect_markers(frame.rgb, frame.K, frame.dist, L, depth=fake)[0]
    assert np.allclose(chosen.T_cam_tag, other, atol=1e-9)
    honest = detect_markers(frame.rgb, frame.K, frame.dist, L, depth=frame.depth)[0]
    assert pose_error(honest.T_cam_tag, scene.T_cam_tag(0))[1] < 1.0
    assert honest.depth_residual < 0.002


def test_depth_gives_the_distance_a_wrong_focal_length_gets_wrong(scene):
    """A focal length believed 3 % short puts the tag 3 % nearer by its pixels alone (12 mm at 0.4 m); with
    the depth image its distance is the measured one, and the pose's depth residual stays small."""
    scene.place_tag(1, make_T([5, 0, 0]))
    scene.place_tag(0, make_T([0, 0, 0]))
    scene.place_camera(look_at([0, 0, 0], 0.4, 20, 30))
    frame = scene.render()
    believed = frame.K.copy()
    believed[0, 0] *= 0.97
    believed[1, 1] *= 0.97
    truth = scene.T_cam_tag(0)
    (pixels_only,) = detect_markers(frame.rgb, believed, frame.dist, L)
    (with_depth,) = detect_markers(frame.rgb, believed, frame.dist, L, depth=frame.depth)
    assert pixels_only.T_cam_tag[2, 3] == pytest.approx(0.97 * truth[2, 3], abs=0.002)
    assert with_depth.T_cam_tag[2, 3] == pytest.approx(truth[2, 3], abs=0.001)
    assert with_depth.solutions[0].range_scale == pytest.approx(1 / 0.97, abs=0.005)
    assert with_depth.depth_residual < 0.002


def test_depth_picks_the_true_tilt_of_a_noisy_distant_tag():
    """A 30 mm tag at 0.6 m with half a pixel of corner noise: by its pixels the mirrored tilt wins in about a
    third of the frames, never with the depth image (the depth of each solution's plane along the sampled
    pixels' rays against the measured one)."""
    glossary = load_glossary()
    cube = glossary.get("red_cube")
    top = make_T([0.0, 0.0, cube.height], Rotation.from_euler("z", 20, degrees=True))
    camera = look_at([0.0, 0.0, cube.height], 0.6, 20, 30)
    truth = observe(cube, top, 0.0, 0.0).rotation
    s = MarkerScene([(cube.tag_id, cube.marker_size)])
    try:
        s.place_tag(0, top)
        s.place_camera(camera)
        mirrored = {False: 0, True: 0}
        for use_depth in mirrored:
            noise = MarkerNoise(corner_px=0.5, seed=4)
            for _ in range(40):
                s.data.time += 0.1
                frame = s.camera.read()
                for m in detect_markers(frame.rgb, frame.K, frame.dist, cube.marker_size,
                                        depth=frame.depth if use_depth else None, noise=noise):
                    tilt = orientation_distance(observe(cube, camera @ m.T_cam_tag, 0.0, 0.0).rotation, truth, cube)
                    mirrored[use_depth] += tilt.item() > 25
    finally:
        s.close()
    assert mirrored[False] >= 5 and mirrored[True] == 0, mirrored


def test_no_markers_and_grey_input(scene):
    scene.place_tag(0, make_T([5, 0, 0]))
    scene.place_tag(1, make_T([5, 1, 0]))
    scene.place_camera(look_at([0, 0, 0], 0.5, 0))
    frame = scene.render()
    assert detect_markers(frame.rgb, frame.K, frame.dist, L) == []
    assert detect_markers(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY), frame.K, frame.dist, L) == []
