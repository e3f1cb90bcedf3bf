"""`bt-runtime teach SKILL`: serve the teaching page (drivers.teach) until Ctrl-C or SIGTERM; `run
--corrections`: the page beside a run (drivers.teach.correct)."""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

from bt_runtime.cli.argtypes import add_robot_argument, port_number
from bt_runtime.cli.bus import stop_on_sigterm
from bt_runtime.util.errors import UserError

from ..backend import add_limit_arguments, limits_from
from ..robot import RobotError

SKILL_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")   # one file-name part, as skills.library takes it
PROJECT_ROOT = Path(__file__).resolve().parents[2]


def register(subparsers) -> None:
    p = subparsers.add_parser("teach", help="teach a skill from the browser: drag the simulated arm, or guide the "
                                            "real one in free drive; kept demonstrations train with `train`")
    p.add_argument("skill", metavar="SKILL", help="the skill taught (pick, place, insert, ...): names the demos")
    p.add_argument("--out", metavar="DIR", help="folder for the kept demonstrations (default: the skill's demos "
                                                "folder, $BT_RUNTIME_DEMOS/SKILL or data/demos/SKILL)")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                   help="demonstration rate, the thesis' 50 to 100 Hz (Table 4.2; in simulation 50 or 100; default 100)")
    p.add_argument("--port", type=port_number, default=8090, help="port on 127.0.0.1 (default 8090; 0 picks a free one)")
    p.add_argument("--seed", type=int, default=0, help="the simulated cell's first layout (New scene: the next)")
    p.add_argument("--scene", metavar="NAME|FILE", help="the simulated cell: a scene of drivers/sim/assets or an "
                                                         "MJCF .xml file (default the full cell)")
    p.add_argument("--randomize", metavar="LEVEL|FILE", help="the cell randomised for each seed as `eval "
                                                              "--randomize` does: level 0, 1, 2 or a scenario file")
    add_robot_argument(p, ("sim", "xarm"), "sim", "sim: the MuJoCo cell, the arm dragged on the page; xarm: the real "
                                                  "arm in free drive (with --ip)")
    p.add_argument("--ip", help="the xArm's address (with --robot xarm)")
    p.add_argument("--open", action="store_true", help="open the page in the default web browser")
    add_limit_arguments(p)
    p.set_defaults(func=_teach)
    if "run" in subparsers.choices:
        _register_corrections(subparsers.choices["run"])


OFFER_S = 30.0   # s a refused skill waits for the person by default (drivers.teach.correct)


def _register_corrections(run) -> None:
    """`run`'s options for the corrections' page (read by `drivers.teach.correct.provide`)."""
    g = run.add_argument_group("corrections (a person takes a running skill over on the teaching page: docs/teach.md)")
    g.add_argument("--corrections", type=port_number, nargs="?", const=8090, metavar="PORT",
                   help="serve the page on 127.0.0.1:PORT (default 8090; 0 picks a free one); with --robot sim "
                        "and --realtime, --rate 50 to 100 (each tick is a sample)")
    g.add_argument("--corrections-out", metavar="DIR",
                   help="corrections go to DIR/SKILL (default: the skill's demos folder, which its model is "
                        "trained from)")
    g.add_argument("--corrections-offer", type=float, default=OFFER_S, metavar="SECONDS",
                   help="a skill whose motion is refused before it moves waits this long for the person to take "
                        f"it over before it fails (default {OFFER_S:g}; 0: it fails at once, as without --corrections)")


def demos_folder(skill: str) -> Path:
    """The skill's demos folder as the skill library reads it (skills.library: $BT_RUNTIME_DEMOS, else
    data/demos of the current folder when it has one, else of the project's checkout)."""
    root = os.environ.get("BT_RUNTIME_DEMOS")
    if root:
        return Path(root) / skill
    here = Path.cwd() / "data" / "demos"
    return (here if here.is_dir() else PROJECT_ROOT / "data" / "demos") / skill


def _teach(args) -> int:
    from .server import TeachServer
    from .session import FreeDriveTeach, SimTeach, Teach

    if not SKILL_NAME.fullmatch(args.skill):
        raise UserError(f"teach: skill name {args.skill!r} is not a plain name (letters, digits, '_', '-', '.')")
    out = Path(args.out) if args.out else demos_folder(args.skill)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"teach: --out {out}: cannot create the folder: {exc.strerror or exc}") from None
    limits = limits_from(vars(args))
    backend = None

    def connect():   # the real arm, once the session's page is ready (FreeDriveTeach.run)
        nonlocal backend
        from ..backend import make_xarm

        backend = make_xarm({"ip": args.ip, "args": args})
        return backend.services["robot"]

    session: Teach
    try:
        if args.robot == "xarm":
            if args.scene or args.randomize:
                raise UserError("teach --robot xarm: --scene and --randomize are for the simulated cell")
            if not args.ip:
                raise UserError("teach --robot xarm: --ip IP is required")
            session = FreeDriveTeach(args.skill, out, connect, args.rate)
        else:
            session = SimTeach(args.skill, out, args.rate, limits, args.seed, args.scene, args.randomize)
    except (ValueError, FileNotFoundError) as exc:
        raise UserError(f"teach: {exc}") from None
    stopping = stop_on_sigterm()
    try:
        server = TeachServer(session, args.port)
    except UserError:
        session.close()
        raise
    try:
        try:
            session.run()
        except RobotError as exc:
            raise UserError(f"teach: {exc}") from None
        server.start()
        print(f"teaching {args.skill} on {server.url} ({'MuJoCo' if args.robot == 'sim' else 'xArm free drive'}); "
              f"kept demonstrations go to {out}; Ctrl-C to stop", flush=True)
        if args.open:
            import webbrowser

            webbrowser.open(server.url)
        while not stopping.is_set():
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
        session.close()
        if backend is not None:
            backend.close()
    return 0
