"""Object tracks benchmark: how often a noisy, moving view makes an object's pose jump, before and after
perception/tracks.py, and what the tracks cost.

A rendered sequence (MuJoCo, real ArUco detection and IPPE on every frame, depth on, the randomised cell's
level-2 detection noise: 0.5 px corner noise, 25 % dropout): the red cube's top tag, bottle_a's side tag and
the basket's tab, seen by a camera that wanders 0.35-0.8 m away and 0-60 deg off the vertical, 10 frames a
second. Per object and frame:
  before   the marker's own choice of its two IPPE solutions (lowest reprojection error, or depth), which the
           filter before tracks.py took as it came
  tracks   the sighting the track accepted (rejected frames hold the track)
A jump is an orientation error above 20 deg (scipy rotation distance to the truth, up to the yaw symmetry).
Also: the frames in which the published pose (the filtered one) shows the object tilted more than 10 deg
(the nodes' `level` limit) or more than 10 mm off, with the tracks and with the same filter fed the markers'
own choices ungated; the longest run of consecutive sightings rejected that agree with each other (what
`confirm` must exceed); and the time of ObjectTracker.update per frame.
Run: MUJOCO_GL=egl python bench/tracks.py [--frames N] [--seed S]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from perception import load_glossary, make_T  # noqa: E402
from perception.markers import MarkerNoise, detect_markers  # noqa: E402
from perception.objects import observe  # noqa: E402
from perception.synthetic import MarkerScene, look_at  # noqa: E402
from perception.tracks import ObjectTracker, rotation_distance  # noqa: E402

JUMP_DEG, LEVEL_DEG, OFF_MM = 20.0, 10.0, 10.0
SIDE = Rotation.from_matrix([[0, 0, 1], [1, 0, 0], [0, 1, 0]])   # tag x along base y, y up, z facing +x


def scene_tags(glossary):
    """(name, tag id, T_base_tag) of the three objects, standing upright."""
    cube, bottle, basket = (glossary.get(n) for n in ("red_cube", "bottle_a", "basket"))
    return [("red_cube", cube.tag_id, make_T([0.0, -0.08, cube.height], Rotation.from_euler("z", 20, degrees=True))),
            ("bottle_a", bottle.tag_id, make_T([0.03, 0.08, bottle.height / 2], SIDE)),
            ("basket", basket.tag_id, make_T([0.06, 0.0, basket.height], Rotation.from_euler("z", 90, degrees=True)))]


def camera_path(n: int, rng) -> list[np.ndarray]:
    """A smooth wander: distance 0.35-0.8 m, 0-60 deg off the vertical, azimuth -60..60 deg (from +x)."""
    phases = rng.uniform(0, 2 * np.pi, 4)
    poses = []
    for i in range(n):
        distance = 0.575 + 0.225 * np.sin(i / 13 + phases[0])
        tilt = 30 + 30 * np.sin(i / 9 + phases[1])
        azimuth = 60 * np.sin(i / 17 + phases[2])
        target = [0.03 + 0.03 * np.sin(i / 7 + phases[3]), 0.0, 0.04]
        poses.append(look_at(target, distance, tilt, azimuth, 10 * np.sin(i / 5)))
    return poses


def run(frames: int, seed: int) -> dict:
    glossary = load_glossary()
    tags = scene_tags(glossary)
    scene = MarkerScene([(tag_id, glossary.by_id(tag_id).marker_size) for _, tag_id, _ in tags])
    for i, (_, _, T) in enumerate(tags):
        scene.place_tag(i, T)
    truth = {name: observe(glossary.get(name), T, 0.0, 0.0) for name, _, T in tags}
    noise = MarkerNoise(corner_px=0.5, dropout=0.25, seed=seed)
    tracks, ungated = ObjectTracker(glossary), ObjectTracker(glossary, gate_position=1e9, gate_angle=1e9)
    stats = {name: dict(seen=0, before=0, accepted=0, wrong=0, rejected=0, moved=0, run=0, longest=0,
                        tilted=0, off=0, tilted_ungated=0, off_ungated=0) for name, _, _ in tags}
    cost = []
    try:
        for k, T_cam in enumerate(camera_path(frames, np.random.default_rng(seed))):
            scene.data.time = 0.1 * k
            scene.place_camera(T_cam)
            frame = scene.render()
            markers = detect_markers(frame.rgb, frame.K, frame.dist, glossary.marker_sizes(), glossary.dictionary,
                                     depth=frame.depth, noise=noise)
            seen = [(m, [s for s in m.plausible() if s.depth_residual is None or s.depth_residual <= 0.02])
                    for m in markers if m.T_cam_tag is not None]
            seen = [(m, s) for m, s in seen if s]
            start = time.perf_counter()
            tracks.update(seen, frame.T_base_cam, frame.timestamp)
            cost.append(time.perf_counter() - start)
            ungated.update([(m, [next(s for s in m.solutions if s.T_cam_tag is m.T_cam_tag)])
                            for m, _ in seen], frame.T_base_cam, frame.timestamp)
            for m, _ in seen:
                name = glossary.by_id(m.id).name
                s, spec = stats[name], glossary.get(name)
                s["seen"] += 1
                chosen = observe(spec, frame.T_base_cam @ m.T_cam_tag, m.reprojection_error, 0.0)
                s["before"] += rotation_distance(chosen.rotation, truth[name].rotation, spec.yaw_symmetry).item() > JUMP_DEG
                decision = tracks.decisions[name]
                if decision.verdict == "rejected":
                    s["rejected"] += 1
                    s["run"] += 1
                    s["longest"] = max(s["longest"], s["run"])
                else:
                    s["run"] = 0
                    s["moved"] += decision.verdict == "moved"
                    s["accepted"] += 1
                    used = decision.sighting.observation
                    s["wrong"] += rotation_distance(used.rotation, truth[name].rotation, spec.yaw_symmetry).item() > JUMP_DEG
                for tracker, suffix in ((tracks, ""), (ungated, "_ungated")):
                    published = tracker.objects[name]
                    s["tilted" + suffix] += published.tilt > LEVEL_DEG
                    s["off" + suffix] += 1000 * np.linalg.norm(published.position - truth[name].position) > OFF_MM
    finally:
        scene.close()
    return {"stats": stats, "update_ms": 1000 * float(np.median(cost)), "frames": frames}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    result = run(args.frames, args.seed)
    print(f"{result['frames']} frames, seed {args.seed}; ObjectTracker.update median {result['update_ms']:.2f} ms/frame")
    print("object     seen  jumps>20deg before | tracks: accepted jumps rejected moved longest-run | "
          "published tilt>10deg / off>10mm: tracks, ungated")
    for name, s in result["stats"].items():
        print(f"{name:<10} {s['seen']:>4}  {s['before']:>17} | {s['accepted']:>16} {s['wrong']:>5} {s['rejected']:>8} "
              f"{s['moved']:>5} {s['longest']:>11} | {s['tilted']:>4} / {s['off']:<4} {s['tilted_ungated']:>4} / "
              f"{s['off_ungated']}")


if __name__ == "__main__":
    main()
