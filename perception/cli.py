"""`bt-runtime detect IMAGE`: markers and their camera-frame poses in one image (and a debug picture)."""

from __future__ import annotations

import json
from pathlib import Path

from bt_runtime.errors import UserError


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
