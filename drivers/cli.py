"""The drivers' commands: `record` (demonstrations), `teach` (drivers.teach: demonstrations from the browser), `serve driver` (the robot on the bus), `stop` (its arm,
by anyone), the emulator's, and the options of `run` that the drivers' backends and services read (`--ip`,
`--human*`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from bt_runtime.cli.argtypes import add_robot_argument, positive_number
from bt_runtime.cli.bus import add_bus_arguments, bus_from_args, check_rate, serve_services, stop_on_sigterm
from bt_runtime.core.backend import make_backend
from bt_runtime.util.errors import UserError

from .backend import add_execution_arguments, add_limit_arguments, add_run_arguments
from .robot import RobotError


def register(subparsers) -> None:
    from .teach.cli import register as register_teach
    from .xarm.emulator.cli import register as register_emulator

    register_emulator(subparsers)
    register_teach(subparsers)
    if "run" in subparsers.choices:
        add_run_arguments(subparsers.choices["run"])
    _register_serve(serve_services(subparsers))
    p = subparsers.add_parser("record", help="record demonstrations (scripted teacher in MuJoCo, or free drive)")
    p.add_argument("skill", help="skill name (the simulated teacher knows pick, pick_side, pick_side_glass, place, pour, shake, insert)")
    p.add_argument("--out", required=True, help="folder for the CSV files")
    p.add_argument("--count", type=int, default=8, help="demonstrations to record (simulation)")
    p.add_argument("--seed", type=int, default=0, help="first seed (scene layout and teacher variation)")
    p.add_argument("--rate", type=float, default=100.0, help="sampling rate in Hz (50..100 on the real arm)")
    add_robot_argument(p, ("sim", "xarm"), "sim", "sim: the MuJoCo cell with the scripted teacher; xarm: the "
                                                  "real arm in free drive")
    p.add_argument("--ip", help="the xArm's address (with --robot xarm)")
    add_limit_arguments(p)
    p.set_defaults(func=_record)
    p = subparsers.add_parser("stop", help="stop the arm a driver serves on the bus (anyone may: a monitor, a "
                                           "second operator; moving it stays the lease holder's)")
    add_bus_arguments(p)
    p.set_defaults(func=_stop)


def _record(args) -> int:
    if args.count < 1 or not 0 < args.rate < math.inf:
        raise UserError(f"record: --count must be at least 1 and --rate positive (got {args.count}, {args.rate})")
    from . import recorder
    from .sim.teacher import SKILLS  # scipy.signal: only when recording
    if args.robot == "xarm" and not 50 <= args.rate <= 250:
        raise UserError(f"record: --rate {args.rate} Hz; the real arm is sampled at 50 to 250 Hz")
    if args.robot != "xarm" and args.skill not in SKILLS:
        raise UserError(f"record: the simulated teacher knows {', '.join(SKILLS)}, not '{args.skill}'")
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"record: --out {args.out}: cannot create the folder: {exc.strerror or exc}") from None
    if args.robot == "xarm":
        from .backend import make_xarm
        robot = make_xarm({"ip": args.ip, "args": args}).services["robot"]
        try:
            out = Path(args.out) / f"{args.skill}_{len(list(Path(args.out).glob('*.csv'))):03d}.csv"
            recorder.record_robot(robot, out, args.rate)
            print(out)
        finally:
            robot.close()
        return 0
    written = recorder.record_sim(args.skill, args.out, args.count, args.seed, args.rate)
    if len(written) < args.count:
        raise UserError(f"record: only {len(written)} of {args.count} demonstrations succeeded")
    return 0


def _stop(args: argparse.Namespace) -> int:
    """`bt-runtime stop`: the driver on the bus stops the arm (decelerating), whoever holds its lease."""
    import socket

    from .remote import RemoteRobot

    with bus_from_args(args) as bus:
        try:
            robot = RemoteRobot(bus, client=f"stop on {socket.gethostname()}")
            robot.stop()
        except RobotError as exc:
            raise UserError(f"stop: {exc}") from None
        robot.close()
    print(f"stopped the arm served on {bus.keys.prefix}")
    return 0


def _register_serve(what) -> None:
    p = what.add_parser("driver", help="the robot: state at >= 100 Hz, commands as queries, a watchdog")
    add_bus_arguments(p)
    add_robot_argument(p, ("sim", "xarm"), None, "sim: the MuJoCo cell, stepped in real time; xarm: the real arm "
                                                "(with --ip)")
    p.add_argument("--ip", help="the xArm controller's address")
    add_execution_arguments(p)
    add_limit_arguments(p)
    p.add_argument("--rate", type=positive_number, default=100.0, metavar="HZ", help="state rate (default 100 Hz)")
    p.add_argument("--watchdog", type=positive_number, metavar="S",
                   help="stop the arm when the commanding runner is silent this long (default drivers.remote."
                        "WATCHDOG_S, 0.3 s)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed")
    p.add_argument("--vision", action="store_true",
                   help="with --robot sim: also publish the objects the simulated wrist camera sees")
    p.add_argument("--vision-rate", type=float, default=10.0, metavar="HZ",
                   help="objects per second of simulation time with --vision (default 10)")
    p.add_argument("--record", metavar="PATH.mcap",
                   help="record the robot state (joints, TCP, gripper) at the state rate, the trajectories it "
                        "executes and the objects on the bus as MCAP (as `run --record`)")
    p.set_defaults(func=_serve_driver)


def _serve_driver(args: argparse.Namespace) -> int:
    from .remote import WATCHDOG_S, serve_robot

    args.watchdog = args.watchdog or WATCHDOG_S

    if args.robot is None:
        raise UserError("serve driver: give --robot sim, or --robot xarm --ip IP")
    sim = args.robot == "sim"
    if not sim and not args.ip:
        raise UserError("serve driver --robot xarm: --ip IP is required")
    if args.rate < 100:
        raise UserError(f"serve driver: --rate must be at least 100 Hz, got {args.rate:g}")
    if args.vision and not sim:
        raise UserError("serve driver --vision: only with --robot sim (beside a real camera run `bt-runtime serve vision`)")
    check_rate(args.vision_rate, "serve driver: --vision-rate")
    if args.record:
        from bt_runtime.observe.mcap_recorder import check_record_path

        check_record_path(args.record)
    backend = make_backend(args.robot, {"seed": args.seed, "ip": args.ip, "headless": True,
                                                            "args": args})
    stopping = stop_on_sigterm()
    step = backend.clock.wait if sim else None  # the stepped clock steps the simulation, paced to wall time
    vision = recorder = None
    try:
        with bus_from_args(args) as bus:
            if args.vision:  # the wrist camera lives in the simulation, so in this process
                from perception.serve import SimVision

                vision = SimVision(backend.services["sim"], backend.services["robot"], bus,
                                   period=1.0 / args.vision_rate)
                step = vision.stepping(step)
            if args.record:
                from bt_runtime.observe.mcap_recorder import McapRecorder

                recorder = McapRecorder(args.record)
                recorder.watch_robot(backend.services["robot"])
                recorder.watch_bus_vision(bus)
                recorder.sample_every(1.0 / args.rate)
            seeing = f", objects at {args.vision_rate:g} Hz of sim time" if vision else ""
            print(f"driver ({'simulation' if sim else 'xArm at ' + args.ip}) serving on {bus.keys.prefix}: "
                  f"state at {args.rate:g} Hz, watchdog {args.watchdog:g} s{seeing}"
                  f"{', recording to ' + args.record if recorder else ''}; Ctrl-C to stop", flush=True)
            try:
                serve_robot(backend.services["robot"], bus, rate_hz=args.rate, watchdog_s=args.watchdog, step=step,
                            should_stop=stopping.is_set)
            finally:
                if vision is not None:
                    vision.close()
                if recorder is not None:
                    recorder.close()
                    print(f"recording: {args.record}", flush=True)
    finally:
        backend.close()
    return 0
