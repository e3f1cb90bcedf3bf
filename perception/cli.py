"""Perception's commands: `detect IMAGE` (markers and their camera-frame poses in one image, and a debug
picture) and `serve vision` (a camera's objects on the bus)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bt_runtime.cli.argtypes import positive_number
from bt_runtime.cli.bus import add_bus_arguments, bus_from_args, check_rate, serve_services, stop_on_sigterm
from bt_runtime.util.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("detect", help="detect ArUco markers in an image and print their poses",
                              description="Detect ArUco markers in IMAGE and print their poses in the camera frame.")
    p.add_argument("image", help="image file (PNG, JPEG, ...)")
    cam = p.add_mutually_exclusive_group(required=True)
    cam.add_argument("--camera-matrix", metavar="FX,FY,CX,CY", help="intrinsics in pixels")
    cam.add_argument("--fovy", type=float, metavar="DEG", help="vertical field of view of an ideal pinhole (MuJoCo)")
    p.add_argument("--dist", metavar="K1,K2,P1,P2[,K3]", help="distortion coefficients (default none)")
    p.add_argument("--marker-length", type=float, metavar="M", help="marker side in m for every id "
                   "(default: per id from the glossary)")
    p.add_argument("--glossary", metavar="PATH", help="object glossary YAML (default: the project's)")
    p.add_argument("--debug", metavar="OUT.png", help="save the image with the detections drawn")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_detect)
    _register_serve(serve_services(subparsers))


def cmd_detect(args) -> int:
    import cv2  # OpenCV and numpy load when the command runs, not when `bt-runtime` starts
    import numpy as np

    from .camera import intrinsics_from_fovy, parse_camera_matrix, parse_numbers
    from .debug import draw_markers, save_image
    from .glossary import load_glossary
    from .markers import detect_markers

    bgr = cv2.imread(args.image, cv2.IMREAD_COLOR) if Path(args.image).is_file() else None
    if bgr is None:
        raise UserError(f"cannot read image {args.image} (missing or not an image)")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    h, w = rgb.shape[:2]
    if args.fovy is not None:
        if not 0 < args.fovy < 180:
            raise UserError(f"--fovy: must be between 0 and 180 degrees, got {args.fovy}")
        K = intrinsics_from_fovy(args.fovy, w, h)
    else:
        K = parse_camera_matrix(args.camera_matrix)
    dist = np.array(parse_numbers(args.dist, "--dist", (4, 5, 8))) if args.dist else np.zeros(5)
    glossary = load_glossary(args.glossary)
    if args.marker_length is not None and args.marker_length <= 0:
        raise UserError(f"--marker-length: must be positive, got {args.marker_length}")
    sizes = args.marker_length or glossary.marker_sizes()
    markers = detect_markers(rgb, K, dist, sizes, glossary.dictionary)
    names = {o.tag_id: o.name for o in glossary}
    if args.debug:
        save_image(Path(args.debug), draw_markers(rgb, markers, K, dist, names))
    records = [{"id": m.id, "name": names.get(m.id), "corners": m.corners.tolist(),
                "T_cam_tag": None if m.T_cam_tag is None else m.T_cam_tag.tolist(),
                "reprojection_error": None if m.T_cam_tag is None else m.reprojection_error} for m in markers]
    if args.json:
        print(json.dumps({"image": args.image, "markers": records}))
    for r in records if not args.json else []:
        if r["T_cam_tag"] is None:
            print(f"tag {r['id']}: not in the glossary, size unknown, no pose")
        else:
            t = np.array(r["T_cam_tag"])[:3, 3]
            print(f"tag {r['id']} ({r['name'] or '?'}): t_cam = [{t[0]:.4f} {t[1]:.4f} {t[2]:.4f}] m, "
                  f"reprojection {r['reprojection_error']:.3f} px")
    if not markers:
        print(f"no markers found in {args.image}")
        return 1
    return 0


def _register_serve(what) -> None:
    p = what.add_parser("vision", help="a camera: objects in the base frame, the wrist pose from the driver's state")
    add_bus_arguments(p)
    p.add_argument("--camera", choices=("opencv", "realsense"), required=True,
                   help="cv2.VideoCapture (with --camera-matrix) or an Intel RealSense (pyrealsense2)")
    p.add_argument("--device", default="0", help="OpenCV device index, video file or stream URL (default 0)")
    p.add_argument("--camera-matrix", metavar="FX,FY,CX,CY", help="OpenCV camera intrinsics in pixels")
    p.add_argument("--dist", metavar="K1,K2,P1,P2[,K3]", help="OpenCV camera distortion (default none)")
    p.add_argument("--width", type=int, help="image width to ask the camera for")
    p.add_argument("--height", type=int, help="image height to ask the camera for")
    p.add_argument("--camera-name", default="wrist_cam", metavar="NAME",
                   help="the camera's entry in the hand-eye file (default wrist_cam)")
    p.add_argument("--hand-eye", metavar="FILE", help="hand-eye extrinsics YAML (default the project's)")
    p.add_argument("--glossary", metavar="FILE", help="object glossary YAML (default the project's)")
    p.add_argument("--rate", type=float, default=10.0, metavar="HZ", help="frames per second (default 10)")
    p.add_argument("--state-timeout", type=positive_number, default=0.2, metavar="S",
                   help="publish nothing while the robot state is older than this (default 0.2 s)")
    p.set_defaults(func=_serve_vision)


def _serve_vision(args: argparse.Namespace) -> int:
    from .glossary import load_glossary
    from .serve import WristPose, camera_pose_fn, open_camera, serve_camera, wrist_extrinsics
    from .service import VisionService

    check_rate(args.rate, "serve vision: --rate")
    if args.state_timeout <= 0:
        raise UserError(f"serve vision: --state-timeout must be positive, got {args.state_timeout:g}")
    glossary = load_glossary(args.glossary)
    extrinsics = wrist_extrinsics(args.hand_eye, args.camera_name)
    with bus_from_args(args) as bus:
        wrist = WristPose(bus, max_age=args.state_timeout)
        camera = open_camera(args.camera, camera_pose_fn(extrinsics, wrist), device=args.device,
                             camera_matrix=args.camera_matrix, dist=args.dist, width=args.width, height=args.height)
        stopping = stop_on_sigterm()
        service = VisionService(camera, glossary)
        try:
            print(f"vision ({args.camera} camera '{args.camera_name}') serving on {bus.keys.vision_objects} at "
                  f"{args.rate:g} Hz; Ctrl-C to stop", flush=True)
            serve_camera(service, bus, args.rate, problem=lambda: wrist.problem, should_stop=stopping.is_set)
        finally:
            service.close()
            wrist.close()
    return 0
