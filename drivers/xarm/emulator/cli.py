"""`bt-runtime xarm-emulator`: an emulated xArm6 controller on loopback, for running any tree "on the real
arm" (`bt-runtime run FILE --robot xarm --ip HOST`) without one. At start it prints the `run` command
that works with the options it was started with (`run_hint`)."""

from __future__ import annotations

import argparse
import shlex

from bt_runtime.bus.session import DEFAULT_ROBOT
from bt_runtime.cli.bus import add_bus_arguments, stop_on_sigterm
from bt_runtime.util.errors import UserError

from .faults import FAULTS

DEFAULT_HOST = "127.0.0.1"
_ANY_ADDRESS = {"0.0.0.0": "127.0.0.1", "[::]": "[::1]"}   # a listener on every address is reached on loopback


def register(subparsers) -> None:
    p = subparsers.add_parser("xarm-emulator", help="an emulated xArm controller (MuJoCo) for the real SDK on loopback")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help="address to serve on, default 127.0.0.1 (the SDK's ports 502 and 30001-30003 are fixed: "
                        "give each emulator its own 127.x.y.z; an address other hosts reach lets each of them "
                        "command the emulated arm, with no authentication, as on a real controller)")
    p.add_argument("--seed", type=int, default=0, help="object placement of the simulated cell (default 0)")
    p.add_argument("--vision", action="store_true",
                   help="publish what the simulated wrist camera sees on the bus (objects in the base frame)")
    p.add_argument("--vision-rate", type=float, default=10.0, metavar="HZ", help="objects per second (default 10)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND@SECONDS",
                   help="inject a fault SECONDS after the first client connects (repeatable); KIND is one of "
                        + "; ".join(f"{name}: {what}" for name, what in FAULTS.items()))
    p.add_argument("--modbus-latency", type=float, default=0.004, metavar="S",
                   help="time one gripper (RS-485) transaction takes (default 0.004 s)")
    add_bus_arguments(p)
    p.set_defaults(func=_run)


def parse_fault(text: str) -> tuple[str, float]:
    """`KIND@SECONDS` -> (kind, seconds); a UserError naming the flag otherwise."""
    kind, _, when = text.partition("@")
    try:
        seconds = float(when)
    except ValueError:
        seconds = -1.0
    if kind not in FAULTS or not 0 <= seconds < float("inf"):
        raise UserError(f"xarm-emulator --fault {text!r}: expected KIND@SECONDS with KIND one of "
                        f"{', '.join(FAULTS)} and SECONDS >= 0")
    return kind, seconds


def _run(args: argparse.Namespace) -> int:
    faults = [parse_fault(f) for f in args.fault]
    if not 0 < args.vision_rate <= 100:
        raise UserError(f"xarm-emulator: --vision-rate must be above 0 and at most 100 Hz, got {args.vision_rate:g}")
    if not 0 <= args.modbus_latency <= 0.1:
        raise UserError(f"xarm-emulator: --modbus-latency must be 0 to 0.1 s, got {args.modbus_latency:g}")
    from bt_runtime.bus.session import Bus, BusConfig

    from .server import XArmEmulator

    stopping = stop_on_sigterm()
    try:
        emulator = XArmEmulator(args.host, seed=args.seed, modbus_latency=args.modbus_latency).start()
    except OSError as exc:
        raise UserError(str(exc)) from None
    bus = None
    try:
        seeing = ""
        if args.vision:
            bus = Bus(BusConfig.from_options(vars(args)))
            emulator.publish_vision(bus, period=1.0 / args.vision_rate)
            seeing = f", the wrist camera's objects on {bus.keys.vision_objects} at {args.vision_rate:g} Hz"
        print(f"xArm emulator on {args.host} (ports 502, 30001-30003), MuJoCo cell seed {args.seed}{seeing}; "
              f"{run_hint(args)}; Ctrl-C to stop", flush=True)
        _serve(emulator, faults, stopping)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.close()
        if bus is not None:
            bus.close()
    return 0


def run_hint(args: argparse.Namespace) -> str:
    """How to run a tree on this emulator: the `bt-runtime run` command, on the same bus as its vision."""
    command = f"bt-runtime run FILE --robot xarm --ip {args.host}"
    if not args.vision:
        return (f"run a tree with `{command}` (trees that look for objects need this emulator started with "
                "--vision, or a `bt-runtime serve vision` on the run's bus)")
    hint = f"run a tree with `{command}{''.join(' ' + option for option in _run_bus_options(args))}`"
    if args.zenoh_config:
        hint += f" (if {args.zenoh_config} listens, give the run a config that connects there instead)"
    return hint


def _run_bus_options(args: argparse.Namespace) -> list[str]:
    """The bus options of a run that joins this emulator's bus: its listeners connected to, its peers too."""
    endpoints = [_reachable(endpoint) for endpoint in args.listen] + list(args.connect)
    options = [f"--connect {shlex.quote(endpoint)}" for endpoint in endpoints]
    if args.zenoh_config:
        options.append(f"--zenoh-config {shlex.quote(args.zenoh_config)}")
    if args.multicast is not None:
        options.append("--multicast" if args.multicast else "--no-multicast")
    if args.robot_name != DEFAULT_ROBOT:
        options.append(f"--robot-name {shlex.quote(args.robot_name)}")
    if args.prefix:
        options.append(f"--prefix {shlex.quote(args.prefix)}")
    return options


def _reachable(endpoint: str) -> str:
    """A listening endpoint as a peer connects to it (an any-address listener on loopback)."""
    protocol, _, rest = endpoint.partition("/")
    host, colon, port = rest.rpartition(":")
    return f"{protocol}/{_ANY_ADDRESS.get(host, host)}{colon}{port}" if colon else endpoint


def _serve(emulator, faults: list[tuple[str, float]], stopping) -> None:
    import time

    pending = sorted(faults, key=lambda f: f[1])
    start = None
    while not stopping.is_set():
        time.sleep(0.01)
        if emulator.physics.error is not None:
            raise UserError(f"xarm-emulator: the simulation stopped: {emulator.physics.error}")
        if start is None and emulator.connections:
            start = time.monotonic()
        while pending and start is not None and time.monotonic() - start >= pending[0][1]:
            kind, at = pending.pop(0)
            emulator.inject(kind)
            print(f"fault injected: {kind} at {at:g} s", flush=True)
