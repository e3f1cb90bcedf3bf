"""`bt-runtime record SKILL --out DIR [--count N] [--seed S] [--rate HZ] [--sim | --robot xarm --ip IP]`."""

from __future__ import annotations

import math
from pathlib import Path

from bt_runtime.errors import UserError


def register(subparsers) -> None:
    from .xarm.emulator.cli import register as register_emulator

    register_emulator(subparsers)
    p = subparsers.add_parser("record", help="record demonstrations (scripted teacher in MuJoCo, or free drive)")
    p.add_argument("skill", help="skill name (the simulated teacher knows pick, place, pour, shake)")
    p.add_argument("--out", required=True, help="folder for the CSV files")
    p.add_argument("--count", type=int, default=8, help="demonstrations to record (simulation)")
    p.add_argument("--seed", type=int, default=0, help="first seed (scene layout and teacher variation)")
    p.add_argument("--rate", type=float, default=100.0, help="sampling rate in Hz (50..100 on the real arm)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--sim", action="store_true", help="the MuJoCo cell with the scripted teacher (default)")
    source.add_argument("--robot", choices=["xarm"], help="the real arm in free drive")
    p.add_argument("--ip", help="the xArm's address (with --robot xarm)")
    p.set_defaults(func=_record)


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
        robot = make_xarm({"ip": args.ip}).services["robot"]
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
