"""CLI commands that join the bus: `monitor`, `view` and the `serve` command that plugins fill (`serve_services`);
`add_bus_arguments`, `bus_from_args`, `check_rate` and `stop_on_sigterm` for the commands of every part."""

from __future__ import annotations

import argparse
import signal
from typing import Any

from ..bus.session import DEFAULT_ROBOT, Bus, BusConfig
from ..observe.status import StatusPublisher
from ..util.errors import UserError
from .argtypes import port_number, positive_number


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


def bus_from_args(args: argparse.Namespace) -> Bus:
    """A bus session with the options `add_bus_arguments` added."""
    return Bus(BusConfig.from_options(vars(args)))


def _monitor(args: argparse.Namespace) -> int:
    from ..observe.monitor import run_monitor
    with bus_from_args(args) as bus:
        return run_monitor(bus, plain=args.plain or None, color=False if args.no_color else None,
                           duration=args.time_limit, until_done=args.until_done)


def _view(args: argparse.Namespace) -> int:
    from ..web import run_view
    with bus_from_args(args) as bus:
        return run_view(bus, args.port, allow_hri=args.allow_hri)


def check_rate(rate: float, what: str) -> None:
    """A UserError naming `what` unless `rate` (Hz) is above 0 and at most 100."""
    if not 0 < rate <= 100:
        raise UserError(f"{what} must be above 0 and at most 100 Hz, got {rate:g}")


class SigtermFlag:
    """Set when the process gets SIGTERM; poll `is_set()` (a serving loop's `should_stop`).

    Not a `threading.Event`: `Event.set` takes the event's lock, and a handler that runs while the main
    thread is inside `Event.wait` (which holds that lock between bytecodes) waits for it forever. That
    deadlock once left the emulator deaf to SIGTERM."""

    def __init__(self) -> None:
        self._set = False
        signal.signal(signal.SIGTERM, self._on_sigterm)

    def _on_sigterm(self, *_: Any) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set


def stop_on_sigterm() -> SigtermFlag:
    """A flag set when the process gets SIGTERM (install from the main thread)."""
    return SigtermFlag()


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("monitor", help="live terminal view of every tree on the bus")
    add_bus_arguments(p)
    p.add_argument("--plain", action="store_true", help="append frames instead of redrawing (default off a tty)")
    p.add_argument("--no-color", action="store_true", help="no ANSI colours (also: NO_COLOR in the environment)")
    p.add_argument("--time-limit", type=positive_number, metavar="S", help="stop after S seconds")
    p.add_argument("--duration", dest="time_limit", type=positive_number, help=argparse.SUPPRESS)   # the old spelling
    p.add_argument("--until-done", action="store_true",
                   help="stop when every tree seen has finished; exit 1 unless all succeeded")
    p.set_defaults(func=_monitor)

    p = subparsers.add_parser("view", help="live web page of every tree on the bus (http://127.0.0.1:PORT/)")
    add_bus_arguments(p)
    p.add_argument("--port", type=port_number, default=8080, help="port on 127.0.0.1 (default 8080; 0 picks a free one)")
    p.add_argument("--allow-hri", action="store_true", help="show buttons that answer human requests")
    p.set_defaults(func=_view)

    serve_services(subparsers)


def serve_services(subparsers: Any) -> Any:
    """The sub-commands of `serve` (created on first use), to which plugins add theirs: drivers add
    `serve driver`, perception `serve vision` (each from its `bt_runtime.commands` entry point)."""
    serve = subparsers.choices.get("serve")
    if serve is None:
        serve = subparsers.add_parser("serve", help="serve a driver or a camera on the bus")
        serve.services = serve.add_subparsers(dest="service", metavar="SERVICE", required=True)
    return serve.services


def status_publisher(args: argparse.Namespace, tree: Any) -> StatusPublisher:
    """`run --publish`: a StatusPublisher for `tree`, on the backend's bus when it has one (`run --robot remote`),
    else on a session of its own (closed when the run stops)."""
    bus = tree.context.services.get("bus") if getattr(tree, "context", None) else None
    if bus is not None:
        return StatusPublisher(bus, tree.name)
    return StatusPublisher(bus_from_args(args), tree.name, close_bus=True)


def replay_view(args: argparse.Namespace, log: Any) -> int:
    """`replay LOG --view`: the recorded run in the web page, to scrub (no bus)."""
    from ..web import ViewServer
    from ..web.replay import snapshots_from_log

    server = ViewServer(args.port, mode="replay")
    for snapshot in snapshots_from_log(log):
        server.publish("status", snapshot)
    server.start()
    print(f"replay of {log.tree} on {server.url}; Ctrl-C to stop", flush=True)
    return server.run_until_interrupted()
