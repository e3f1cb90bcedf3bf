"""Object tracks benchmark: how often a noisy, moving view makes an object's pose jump, with the tracker
before perception/tracks.py (commit bf84375, read from git) and with the tracks, and what the tracks cost.

A rendered sequence (MuJoCo, real ArUco detection and IPPE on every frame, depth on, the randomised cell's
level-2 detection noise: 0.5 px corner noise, 25 % dropout): the red cube's top tag, bottle_a's side tag and
the basket's tab, seen by a camera that wanders 0.35-0.8 m away and 0-60 deg off the vertical, 10 frames a
second. Per object and frame:
  sightings  orientation error above 20 deg (tracks.orientation_distance to the truth) of
             the sighting used: before, the marker's own choice of its two IPPE solutions (lowest
             reprojection error, or depth), which the old tracker took as it came; with the tracks, the one
             accepted (a rejected frame holds the track)
  published  the pose locate() gives: tilted more than 10 deg (the nodes' `level` limit), more than 10 mm
             off, yaw more than 10 deg off
and the longest run of consecutive rejected sightings (what `confirm` must exceed), and the time of
ObjectTracker.update per frame against detect_markers on the same frame.
Run: MUJOCO_GL=egl python bench/tracks.py [--frames N] [--seed S] [--baseline REV]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from perception import load_glossary, make_T  # noqa: E402
from perception.markers import MarkerNoise, detect_markers  # noqa: E402
from perception.objects import observe, wrap_yaw  # noqa: E402
from perception.synthetic import MarkerScene, look_at  # noqa: E402
from perception.tracks import ObjectTracker, orientation_distance  # noqa: E402

JUMP_DEG, LEVEL_DEG, OFF_MM, YAW_DEG = 20.0, 10.0, 10.0, 10.0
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


def baseline_tracker(rev: str, glossary):
    """The ObjectTracker of perception/objects.py at git revision `rev` (before tracks.py), loaded from git."""
    root = Path(__file__).resolve().parent.parent
    source = subprocess.run(["git", "show", f"{rev}:perception/objects.py"], cwd=root, capture_output=True,
                            text=True, check=True).stdout
    module = importlib.util.module_from_spec(importlib.util.spec_from_loader("perception._baseline", loader=None))
    module.__package__ = "perception"   # its relative imports: today's glossary and markers, same interface
    sys.modules[module.__name__] = module   # dataclasses look their module up
    exec(compile(source, f"{rev}:perception/objects.py", "exec"), module.__dict__)
    return module.ObjectTracker(glossary)


def published_errors(obj, truth, spec) -> tuple[bool, bool, bool]:
    """(tilted beyond the level limit, off beyond OFF_MM, yaw off beyond YAW_DEG) of a published object."""
    yaw = abs(np.degrees(wrap_yaw(obj.yaw - truth.yaw, spec.yaw_symmetry)))
    return (obj.tilt > LEVEL_DEG, 1000 * np.linalg.norm(obj.position - truth.position) > OFF_MM, yaw > YAW_DEG)


def run(frames: int, seed: int, baseline: str) -> dict:
    glossary = load_glossary()
    tags = scene_tags(glossary)
    scene = MarkerScene([(tag_id, glossary.by_id(tag_id).marker_size) for _, tag_id, _ in tags])
    for i, (_, _, T) in enumerate(tags):
        scene.place_tag(i, T)
    truth = {name: observe(glossary.get(name), T, 0.0, 0.0) for name, _, T in tags}
    noise = MarkerNoise(corner_px=0.5, dropout=0.25, seed=seed)
    tracks, old = ObjectTracker(glossary), baseline_tracker(baseline, glossary)
    keys = ("seen", "jumps_old", "jumps", "rejected", "moved", "run", "longest",
            "tilted_old", "off_old", "yaw_old", "tilted", "off", "yaw")
    stats = {name: dict.fromkeys(keys, 0) for name, _, _ in tags}
    cost, detection = [], []
    try:
        for k, T_cam in enumerate(camera_path(frames, np.random.default_rng(seed))):
            scene.data.time = 0.1 * k
            scene.place_camera(T_cam)
            frame = scene.render()
            start = time.perf_counter()
            markers = detect_markers(frame.rgb, frame.K, frame.dist, glossary.marker_sizes(), glossary.dictionary,
                                     depth=frame.depth, noise=noise)
            detection.append(time.perf_counter() - start)
            markers = [m for m in markers if m.T_cam_tag is not None]
            # as VisionService.process: solutions the depth disagrees with are left out (before: markers)
            seen = [(m, [s for s in m.plausible() if s.depth_residual is None or s.depth_residual <= 0.02])
                    for m in markers]
            seen = [(m, s) for m, s in seen if s]
            start = time.perf_counter()
            tracks.update(seen, frame.T_base_cam, frame.timestamp)
            cost.append(time.perf_counter() - start)
            old.update([(m, frame.T_base_cam @ m.T_cam_tag) for m in markers if m.depth_residual is None
                        or m.depth_residual <= 0.02], frame.timestamp)
            for m, _ in seen:
                name = glossary.by_id(m.id).name
                s, spec = stats[name], glossary.get(name)
                s["seen"] += 1
                own = observe(spec, frame.T_base_cam @ m.T_cam_tag, m.reprojection_error, 0.0)
                s["jumps_old"] += orientation_distance(own.rotation, truth[name].rotation, spec).item() > JUMP_DEG
                decision = tracks.decisions[name]
                if decision.verdict == "rejected":
                    s["rejected"] += 1
                    s["run"] += 1
                    s["longest"] = max(s["longest"], s["run"])
                else:
                    s["run"] = 0
                    s["moved"] += decision.verdict == "moved"
                    used = decision.sighting.observation
                    s["jumps"] += orientation_distance(used.rotation, truth[name].rotation, spec).item() > JUMP_DEG
                for tracker, suffix in ((old, "_old"), (tracks, "")):
                    for key, bad in zip(("tilted", "off", "yaw"), published_errors(tracker.objects[name], truth[name], spec),
                                        strict=True):
                        s[key + suffix] += bad
    finally:
        scene.close()
    return {"stats": stats, "update_ms": 1000 * float(np.median(cost)), "detect_ms": 1000 * float(np.median(detection)),
            "frames": frames}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--baseline", default="bf84375", help="git revision of the tracker before tracks.py")
    args = parser.parse_args()
    r = run(args.frames, args.seed, args.baseline)
    print(f"{r['frames']} frames, seed {args.seed}; median per frame: ObjectTracker.update {r['update_ms']:.2f} ms, "
          f"detect_markers {r['detect_ms']:.2f} ms")
    print(f"{'':10} {'':>5} | sightings >{JUMP_DEG:g} deg off     | published: tilt >{LEVEL_DEG:g} deg, "
          f">{OFF_MM:g} mm off, yaw >{YAW_DEG:g} deg off")
    print(f"{'object':10} {'seen':>5} | before tracks rejected moved run | before         tracks")
    for name, s in r["stats"].items():
        print(f"{name:<10} {s['seen']:>5} | {s['jumps_old']:>6} {s['jumps']:>6} {s['rejected']:>8} {s['moved']:>5} "
              f"{s['longest']:>3} | {s['tilted_old']:>3} {s['off_old']:>3} {s['yaw_old']:>3}    "
              f"{s['tilted']:>3} {s['off']:>3} {s['yaw']:>3}")


if __name__ == "__main__":
    main()
