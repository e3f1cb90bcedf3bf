"""Vision benchmark: detection + pose speed on one core, and pose error against MuJoCo's ground truth.

Renders one 30 mm tag (the cubes' size) from 0.3 to 0.7 m and 0 to 60 degrees of tilt at 640x480 and
1280x720, then times and scores:
  plain     ArucoDetector, no corner refinement, no pose (the baseline the ratios are against)
  subpix    SUBPIX refinement + IPPE_SQUARE pose
  apriltag  APRILTAG refinement (whole frame) + IPPE_SQUARE pose
  ours      perception.detect_markers: no refinement in the detector, edge-line fit around each marker,
            IPPE_SQUARE pose with both solutions checked
Run: MUJOCO_GL=egl python bench/vision.py [--frames N]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from perception.markers import detect_markers, marker_points  # noqa: E402
from perception.synthetic import MarkerScene, look_at  # noqa: E402

LENGTH = 0.030


def opencv_method(refinement, with_pose=True):
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = refinement
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)

    def run(gray, K, dist):
        corners, ids, _ = det.detectMarkers(gray)
        if ids is None or not with_pose:
            return []
        poses = []
        for c in corners:
            _, rvec, tvec = cv2.solvePnP(marker_points(LENGTH), c.reshape(4, 2), K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
            poses.append(T)
        return poses
    return run


def ours(gray, K, dist):
    return [m.T_cam_tag for m in detect_markers(gray, K, dist, LENGTH)]


def render_set(width, height, n, rng):
    scene = MarkerScene([(1, LENGTH)], width, height, fovy=45.0, depth=False)
    frames = []
    for _ in range(n):
        # The target wanders over the middle of the view so the tag is not always at the image centre.
        target = np.array([*rng.uniform(-0.05, 0.05, 2), 0.0])
        tag_yaw = Rotation.from_euler("z", rng.uniform(0, 360), degrees=True)
        scene.place_tag(0, np.block([[tag_yaw.as_matrix(), target[:, None]], [0, 0, 0, 1]]))
        scene.place_camera(look_at([0, 0, 0], rng.uniform(0.3, 0.7), rng.uniform(0, 60), rng.uniform(0, 360),
                                   rng.uniform(-20, 20)))
        f = scene.render()
        frames.append((cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY), f.K, f.dist, scene.T_cam_tag(0)))
    scene.close()
    return frames


def time_fps(fn, frames, min_seconds=1.0):
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_seconds or count < len(frames):
        gray, K, dist, _ = frames[count % len(frames)]
        fn(gray, K, dist)
        count += 1
    return count / (time.perf_counter() - t0)


def errors(fn, frames):
    pos, rot = [], []
    for gray, K, dist, truth in frames:
        poses = fn(gray, K, dist)
        if poses:
            T = poses[0]
            pos.append(np.linalg.norm(T[:3, 3] - truth[:3, 3]) * 1000)
            rot.append(np.degrees(Rotation.from_matrix(T[:3, :3].T @ truth[:3, :3]).magnitude()))
    return np.array(pos), np.array(rot)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40, help="rendered poses per resolution")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    methods = {"plain": opencv_method(cv2.aruco.CORNER_REFINE_NONE, with_pose=False),
               "subpix": opencv_method(cv2.aruco.CORNER_REFINE_SUBPIX),
               "apriltag": opencv_method(cv2.aruco.CORNER_REFINE_APRILTAG),
               "ours": ours}
    rng = np.random.default_rng(args.seed)
    print("one core (cv2.setNumThreads(1)); 30 mm tag, 0.3-0.7 m, 0-60 deg tilt; ratios vs 'plain'")
    for width, height in [(640, 480), (1280, 720)]:
        frames = render_set(width, height, args.frames, rng)
        base = time_fps(methods["plain"], frames)
        print(f"\n{width}x{height}, {len(frames)} poses")
        print(f"  {'method':9s} {'fps':>7s} {'x plain':>8s} {'found':>6s} {'pos med':>8s} {'pos p90':>8s} "
              f"{'rot med':>8s} {'rot p90':>8s}")
        for name, fn in methods.items():
            fps = base if name == "plain" else time_fps(fn, frames)
            if name == "plain":
                print(f"  {name:9s} {fps:7.0f} {1.0:8.2f}      -   (detection only)")
                continue
            pos, rot = errors(fn, frames)
            print(f"  {name:9s} {fps:7.0f} {fps / base:8.2f} {len(pos):3d}/{len(frames):<2d} {np.median(pos):6.2f}mm "
                  f"{np.percentile(pos, 90):6.2f}mm {np.median(rot):6.3f}deg {np.percentile(rot, 90):6.3f}deg")
    print("\ngoals at 640x480: ours >= 250 fps, median position error <= 0.8 mm, rotation <= 0.4 deg")


if __name__ == "__main__":
    main()
