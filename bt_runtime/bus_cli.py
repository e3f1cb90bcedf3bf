"""CLI commands that join the bus: `monitor`, `view`, `serve driver`, `serve vision`; `add_bus_arguments`
for the rest."""

from __future__ import annotations

import argparse
import signal
import threading
from typing import Any

from .argtypes import port_number, positive_number
from .backend import make_backend
from .bus import DEFAULT_ROBOT, Bus, BusConfig
from .errors import UserError
from .status import StatusPublisher


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of every command that joins the bus (read back with `BusConfig.from_options(vars(args))`)."""
    group = parser.add_argument_group(
        "bus (zenoh)", "without --connect, --listen or --zenoh-config the bus stays on this machine "
        "(loopback, port 7447); the bus has no authentication of its own: see docs/security.md")
    group.add_argument("--connect", action="append", metavar="ENDPOINT", default=[],
                       help="zenoh endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable)")
    group.add_argument("--listen", action="append", metavar="ENDPOINT", default=[],
                       help="zenoh endpoint to listen on, e.g. tcp/192.168.1.10:7447 (repeatable; "
                       "every host that reaches it can command the arm unless --zenoh-config restricts it)")
    group.add_argument("--zenoh-config", metavar="FILE", help="zenoh JSON5 config file (TLS, access control, ...); "
                       "the options above are applied on top of it")
    group.add_argument("--mode", choices=("peer", "client", "router"),
                       help="zenoh mode (default: the --zenoh-config file's, else peer)")
    scouting = group.add_mutually_exclusive_group()
    scouting.add_argument("--multicast", action="store_true", default=None,
                          help="find peers by multicast scouting on the LAN (off unless asked for)")
    scouting.add_argument("--no-multicast", dest="multicast", action="store_false",
                          help="no multicast scouting, even if the --zenoh-config file enables it")
    group.add_argument("--robot-name", default=DEFAULT_ROBOT, metavar="NAME",
                       help=f"robot cell name; the key prefix is cobot/NAME (default {DEFAULT_ROBOT})")
    group.add_argument("--prefix", metavar="PREFIX", help="key-expression prefix (default cobot/<robot-name>)")


def _bus(args: argparse.Namespace) -> Bus:
    return Bus(BusConfig.from_options(vars(args)))


def _monitor(args: argparse.Namespace) -> int:
    from .monitor import run_monitor
    with _bus(args) as bus:
        return run_monitor(bus, plain=args.plain or None, color=False if args.no_color else None,
                           duration=args.duration, until_done=args.until_done)


def _view(args: argparse.Namespace) -> int:
    from .web import run_view
    with _bus(args) as bus:
        return run_view(bus, args.port, allow_hri=args.allow_hri)


def _serve_driver(args: argparse.Namespace) -> int:
    try:  # imported here: the runtime core does not depend on drivers
        from drivers.remote import serve_robot
    except ImportError as exc:
        raise UserError(f"serve driver: the drivers package is not available: {exc}") from None
    if args.sim == (args.robot is not None):
        raise UserError("serve driver: give either --sim or --robot xarm --ip IP")
    if args.robot is not None and not args.ip:
        raise UserError("serve driver --robot xarm: --ip IP is required")
    if args.rate < 100:
        raise UserError(f"serve driver: --rate must be at least 100 Hz, got {args.rate:g}")
    if args.vision and not args.sim:
        raise UserError("serve driver --vision: only with --sim (beside a real camera run `bt-runtime serve vision`)")
    _check_rate(args.vision_rate, "serve driver: --vision-rate")
    backend = make_backend("sim" if args.sim else "xarm", {"seed": args.seed, "ip": args.ip, "headless": True})
    stopping = _stop_on_sigterm()
    step = backend.clock.wait if args.sim else None  # the stepped clock steps the simulation, paced to wall time
    vision = None
    try:
        with _bus(args) as bus:
            if args.vision:  # the wrist camera lives in the simulation, so in this process
                from perception.serve import SimVision

                vision = SimVision(backend.services["sim"], backend.services["robot"], bus,
                                   period=1.0 / args.vision_rate)
                step = vision.stepping(step)
            seeing = f", objects at {args.vision_rate:g} Hz of sim time" if vision else ""
            print(f"driver ({'simulation' if args.sim else 'xArm at ' + args.ip}) serving on {bus.keys.prefix}: "
                  f"state at {args.rate:g} Hz, watchdog {args.watchdog:g} s{seeing}; Ctrl-C to stop", flush=True)
            try:
                serve_robot(backend.services["robot"], bus, rate_hz=args.rate, watchdog_s=args.watchdog, step=step,
                            should_stop=stopping.is_set)
            finally:
                if vision is not None:
                    vision.close()
    finally:
        backend.close()
    return 0


def _check_rate(rate: float, what: str) -> None:
    if not 0 < rate <= 100:
        raise UserError(f"{what} must be above 0 and at most 100 Hz, got {rate:g}")


def _stop_on_sigterm() -> threading.Event:
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    return stopping


def _serve_vision(args: argparse.Namespace) -> int:
    try:  # imported here: the runtime core does not depend on perception
        from perception import VisionService, load_glossary
        from perception.serve import WristPose, camera_pose_fn, open_camera, serve_camera, wrist_extrinsics
    except ImportError as exc:
        raise UserError(f"serve vision: the perception package is not available: {exc}") from None
    _check_rate(args.rate, "serve vision: --rate")
    if args.state_timeout <= 0:
        raise UserError(f"serve vision: --state-timeout must be positive, got {args.state_timeout:g}")
    glossary = load_glossary(args.glossary)
    extrinsics = wrist_extrinsics(args.hand_eye, args.camera_name)
    with _bus(args) as bus:
        wrist = WristPose(bus, max_age=args.state_timeout)
        camera = open_camera(args.camera, camera_pose_fn(extrinsics, wrist), device=args.device,
                             camera_matrix=args.camera_matrix, dist=args.dist, width=args.width, height=args.height)
        stopping = _stop_on_sigterm()
        service = VisionService(camera, glossary)
        try:
            print(f"vision ({args.camera} camera '{args.camera_name}') serving on {bus.keys.vision_objects} at "
                  f"{args.rate:g} Hz; Ctrl-C to stop", flush=True)
            serve_camera(service, bus, args.rate, problem=lambda: wrist.problem, should_stop=stopping.is_set)
        finally:
            service.close()
            wrist.close()
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("monitor", help="live terminal view of every tree on the bus")
    add_bus_arguments(p)
    p.add_argument("--plain", action="store_true", help="append frames instead of redrawing (default off a tty)")
    p.add_argument("--no-color", action="store_true", help="no ANSI colours (also: NO_COLOR in the environment)")
    p.add_argument("--duration", type=positive_number, metavar="S", help="stop after S seconds")
    p.add_argument("--until-done", action="store_true",
                   help="stop when every tree seen has finished; exit 1 unless all succeeded")
    p.set_defaults(func=_monitor)

    p = subparsers.add_parser("view", help="live web page of every tree on the bus (http://127.0.0.1:PORT/)")
    add_bus_arguments(p)
    p.add_argument("--port", type=port_number, default=8080, help="port on 127.0.0.1 (default 8080; 0 picks a free one)")
    p.add_argument("--allow-hri", action="store_true", help="show buttons that answer human requests")
    p.set_defaults(func=_view)

    serve = subparsers.add_parser("serve", help="serve a driver or a camera on the bus")
    what = serve.add_subparsers(dest="service", metavar="SERVICE", required=True)
    p = what.add_parser("driver", help="the robot: state at >= 100 Hz, commands as queries, a watchdog")
    add_bus_arguments(p)
    p.add_argument("--sim", action="store_true", help="the MuJoCo cell, stepped in real time")
    p.add_argument("--robot", choices=("xarm",), help="a real robot (with --ip)")
    p.add_argument("--ip", help="the xArm controller's address")
    p.add_argument("--rate", type=positive_number, default=100.0, metavar="HZ", help="state rate (default 100 Hz)")
    p.add_argument("--watchdog", type=positive_number, default=0.5, metavar="S",
                   help="stop the arm when the commanding runner is silent this long (default 0.5 s)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed")
    p.add_argument("--vision", action="store_true",
                   help="with --sim: also publish the objects the simulated wrist camera sees")
    p.add_argument("--vision-rate", type=float, default=10.0, metavar="HZ",
                   help="objects per second of simulation time with --vision (default 10)")
    p.set_defaults(func=_serve_driver)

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


def status_publisher(args: argparse.Namespace, tree: Any) -> StatusPublisher:
    """`run --publish`: a StatusPublisher for `tree`, on the backend's bus when it has one (`run --remote`),
    else on a session of its own (closed when the run stops)."""
    bus = tree.context.services.get("bus") if getattr(tree, "context", None) else None
    if bus is not None:
        return StatusPublisher(bus, tree.name)
    return StatusPublisher(_bus(args), tree.name, close_bus=True)


def replay_view(args: argparse.Namespace, log: Any) -> int:
    """`replay LOG --view`: the recorded run in the web page, to scrub (no bus)."""
    from .web import ViewServer
    from .web.replay import snapshots_from_log

    server = ViewServer(args.port, mode="replay")
    for snapshot in snapshots_from_log(log):
        server.publish("status", snapshot)
    server.start()
    print(f"replay of {log.tree} on {server.url}; Ctrl-C to stop", flush=True)
    return server.run_until_interrupted()
