"""`bt-runtime`: validate, show, convert, run, nodes, schema, replay, and the sub-commands plugins register.

Exit status: 0 success, 1 the tree failed, 2 invalid input, 3 a node raised, 130 interrupted (the arm stopped
first).
Plugins add sub-commands through the entry-point group ``bt_runtime.commands`` (``register(subparsers)``);
a plugin's ``register`` may also add to the core's commands: the options of ``run`` its backends and
services read (``subparsers.choices["run"]``), and services of ``serve`` (``bus_cli.serve_services``).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import traceback
from importlib.metadata import entry_points
from pathlib import Path

import py_trees

from .. import nodes  # noqa: F401  (registers the core node types)
from ..core.backend import arrange_cell, backend_names, make_backend
from ..core.clock import PacedClock, SteppedClock
from ..core.context import Context
from ..core.registry import REGISTRY
from ..nodes.base import missing_services
from ..observe.recorder import FlightRecorder, node_table
from ..observe.render import as_json, ascii_tree, dot
from ..observe.replay import read_log, state_text, timeline
from ..run.runner import Observer, Runner, tree_failure
from ..tree.loader import build_tree, check_entries
from ..tree.schema import json_schema, node_reference
from ..tree.treefile import TreeDoc, read_tree
from ..util.errors import EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK, NodeCrashed, TreeError, UserError
from ..util.fileio import check_writable
from ..util.termtext import printable, printable_lines
from .argtypes import (
    add_robot_argument,
    add_tree_options,
    parse_sets,
    port_number,
    positive_number,
    tick_rate,
)
from .presets import add_preset_argument, with_preset


def _check_log(path: str) -> None:
    """Fail before a backend starts when the flight log cannot be written (its folder is created)."""
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--log {path}: cannot create its folder: {exc.strerror or exc}") from None
    try:
        check_writable(path)   # a link, a folder, a device or a FIFO there is refused (as --record's)
    except OSError as exc:
        raise UserError(f"--log {printable(path)}: {exc.strerror or exc}") from None
    if not os.access(Path(path).parent, os.W_OK):
        raise UserError(f"--log {printable(path)}: not a writable file path")


def _read(args: argparse.Namespace, path: str) -> TreeDoc:
    """read_tree with the command's --include-dir folders (and plugins unless the command gates them)."""
    return read_tree(path, include_dirs=args.include_dir, plugins=getattr(args, "allow_plugins", True))


def expectation_problems(doc: TreeDoc) -> list[str]:
    """What the plugins' checks of success predicates (entry points `bt_runtime.expectations`: a function
    of the tree giving `FILE:LINE:COLUMN: message` lines) refuse in the tree's `expect:`."""
    if not doc.expect:
        return []
    return [p for ep in sorted(entry_points(group="bt_runtime.expectations"), key=lambda e: e.name)
            for p in ep.load()(doc)]


def cmd_validate(args: argparse.Namespace) -> int:
    bad = 0
    for path in args.files:
        try:
            problems = expectation_problems(_read(args, path))
            if problems:
                raise TreeError(problems)
            print(f"{path}: ok")
        except TreeError as exc:
            bad += 1
            print(printable_lines(str(exc)), file=sys.stderr)
    if bad:
        print(f"{bad} of {len(args.files)} file(s) invalid", file=sys.stderr)
    return EXIT_INVALID if bad else EXIT_OK


def cmd_show(args: argparse.Namespace) -> int:
    tree = build_tree(_read(args, args.file))
    table = node_table(tree.root)
    print({"ascii": lambda: ascii_tree(table), "dot": lambda: dot(table, tree.name),
           "json": lambda: as_json(table, tree.name)}[args.format]())
    return EXIT_OK


def cmd_subtrees(args: argparse.Namespace) -> int:
    from ..tree.subtrees import listing

    print(listing([_read(args, path) for path in args.files], markdown=args.format == "markdown"))
    return EXIT_OK


def _emit(text: str, out: str | None) -> int:
    """`text` to the file `out` (written atomically) or, without one, to standard output."""
    if out:
        from ..util.fileio import write_atomic

        write_atomic(out, text)
        print(f"wrote {out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return EXIT_OK


def cmd_convert(args: argparse.Namespace) -> int:
    # BT.CPP XML only when asked for
    from ..interop.convert import convert, converted_include, converted_includes, includes

    doc = _read(args, args.file)
    text = convert(doc, args.to)
    if args.with_includes:
        if not args.out:
            raise UserError("convert --with-includes writes the included files beside --out FILE: give --out")
        for path, included in converted_includes(doc, args.to, Path(args.out), lambda p: _read(args, p)):
            path.parent.mkdir(parents=True, exist_ok=True)
            _emit(included, str(path))
    elif includes(doc):
        print(f"note: {args.file} includes {', '.join(includes(doc))}: what is written includes "
              f"{', '.join(converted_include(p, args.to) for p in includes(doc))}; --with-includes converts "
              "those files too", file=sys.stderr)
    return _emit(text, args.out)


def _default_robot() -> str:
    names = backend_names()
    return "sim" if "sim" in names else "none"


def cmd_run(args: argparse.Namespace) -> int:
    doc = _read(args, args.file)
    overrides = with_preset(args.preset, doc.name, parse_sets(args.set))
    check_entries(doc, overrides)  # a --set key the tree lacks, a value its parameters refuse: before the backend
    if args.groot2 is None and args.groot2_listen is not None:
        raise UserError("--groot2-listen: only with --groot2 PORT")
    if (args.debug or args.breakpoints) and not (args.debug and args.publish):
        raise UserError("--debug and --break: only with --publish --debug (the debugger's commands come over the bus)")
    if args.log:
        _check_log(args.log)
    if args.record:
        from ..observe.mcap_recorder import check_record_path  # mcap only when asked for

        check_record_path(args.record)
    # the options plugins added to `run` (--ip, --human, ...) reach their backends and services in "args"
    options = {"seed": args.seed, "tree": str(args.file), "rate": args.rate, "publish": args.publish, "headless": True, "args": args}
    backend = make_backend(args.robot, options)
    try:
        notice = arrange_cell(backend, doc.setup, str(args.file))
        if notice:
            print(notice, file=sys.stderr)
        clock = backend.clock
        if args.realtime and isinstance(clock, SteppedClock):
            clock = PacedClock(clock)
        context = Context(clock=clock, services=backend.services, seed=args.seed, tick_hooks=backend.tick_hooks)
        tree = build_tree(doc, overrides, context)
        missing = missing_services(tree.root, context.services)
        if missing:   # before the first tick: not at the first node that moves, looks or asks
            raise TreeError(missing)
        observers: list[Observer] = [FlightRecorder(args.log)] if args.log else []
        if args.record:
            from ..observe.mcap_recorder import McapRecorder

            observers.append(McapRecorder(args.record))
        if args.publish:
            from .bus import status_publisher  # zenoh only when asked for

            publisher = status_publisher(args, tree)
            observers.append(publisher)
            print(f"publishing {tree.name}'s status on the bus: watch it with `bt-runtime monitor`, or "
                  "`bt-runtime view --port 8080` and open http://127.0.0.1:8080/", file=sys.stderr)
        debugger = None
        if args.debug:
            from ..run.debugger import Debugger

            try:
                debugger = Debugger(tree, publisher.bus, lambda: _read(args, args.file), args.breakpoints)
            except ValueError as exc:
                raise UserError(f"--{exc}") from None
        if args.groot2 is not None:
            from ..interop.groot2 import LOOPBACK, Groot2Publisher  # its wire protocol only when asked for

            host = args.groot2_listen or LOOPBACK
            observers.append(Groot2Publisher(tree, args.groot2, host, debugger))
            print(f"serving {printable(tree.name)} to Groot2 on {host} port {args.groot2}: in Groot2's Monitor, "
                  "connect to that address and port", file=sys.stderr)
        try:
            result = Runner(tree, rate=args.rate, time_limit=args.time_limit, observers=observers,
                            debugger=debugger).run()
        except (UserError, KeyboardInterrupt):
            raise
        except Exception as exc:  # a bug in a node (a plugin's, often): one message, its own exit status
            raise NodeCrashed(crash_report(exc) + (f"; flight log: {args.log}" if args.log else "")) from exc
    finally:
        backend.close()
    print(f"{printable(tree.name)}: {result.status.name} ({result.reason}) after {result.ticks} ticks, "
          f"{result.time:.2f} s runner time" + (f", {result.overruns} overruns" if result.overruns else ""),
          file=sys.stderr)
    if result.status == py_trees.common.Status.FAILURE and result.reason == "finished":   # halted runs keep no failed path
        print(f"  failed at {printable(tree_failure(tree.root))}", file=sys.stderr)
    for path, what in ((args.log, "flight log"), (args.record, "recording (Foxglove opens it)")):
        if path:
            print(f"{what}: {printable(path)}  (bt-runtime replay {printable(path)})", file=sys.stderr)
    return result.exit_code


def crash_report(exc: BaseException) -> str:
    """Which node raised `exc`, where: "node 'Boom' raised RuntimeError at boom.py:11 (in update): ...; the
    tree was halted" (the innermost behaviour among the traceback's frames' `self`)."""
    node, frame = None, None
    for frame, _ in traceback.walk_tb(exc.__traceback__):
        owner = frame.f_locals.get("self")
        if isinstance(owner, py_trees.behaviour.Behaviour):
            node = owner
    where = "" if frame is None else f" at {frame.f_code.co_filename}:{frame.f_lineno} (in {frame.f_code.co_name})"
    who = "the runner" if node is None else f"node '{node.name}'"
    return f"{who} raised {type(exc).__name__}{where}: {exc}; the tree was halted"  # main() escapes it


def cmd_nodes(args: argparse.Namespace) -> int:
    for warning in REGISTRY.load_entry_points():
        print(f"warning: {warning}", file=sys.stderr)
    specs = REGISTRY.specs()
    if args.type:
        spec = REGISTRY.get(args.type)
        if spec is None:
            raise UserError(f"unknown node type '{args.type}'{REGISTRY.suggest(args.type)}")
        specs = [spec]
    if args.format == "json":
        print(json.dumps({s.type: json_schema()["definitions"][f"node_{s.type}"] for s in specs}, indent=2))
        return EXIT_OK
    from ..core.registry import Registry

    subset = Registry()
    for spec in specs:
        subset.add(spec)
    if args.format == "btcpp":
        from ..interop.btcpp_write import node_models_xml

        print(node_models_xml(subset), end="")
    else:
        print(node_reference(subset, markdown=args.format == "markdown"), end="")
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    REGISTRY.load_entry_points()
    text = json.dumps(json_schema(), indent=2) + "\n"
    return _emit(text, args.out)


def cmd_replay(args: argparse.Namespace) -> int:
    log = read_log(args.log)
    for warning in log.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if args.view:
        from .bus import replay_view

        return replay_view(args, log)
    if args.tick is None:
        print(timeline(log))
    else:
        print(state_text(log, args.tick, colour=sys.stdout.isatty()))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bt-runtime", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check tree files (exit 2 when one is invalid)")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--allow-plugins", action="store_true",
                   help="import the files' plugins (Python code: only for files you trust)")
    add_tree_options(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("show", help="print a tree")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--format", choices=("ascii", "dot", "json"), default="ascii")
    add_tree_options(p)
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("subtrees", help="the subtrees tree files offer (with their includes'), with their ports")
    p.add_argument("files", nargs="+", metavar="FILE", help="e.g. trees/*.yaml")
    p.add_argument("--format", choices=("text", "markdown"), default="text")
    add_tree_options(p)
    p.set_defaults(func=cmd_subtrees)

    p = sub.add_parser("convert", help="write a tree as BehaviorTree.CPP 4 XML (Groot2) or as YAML")
    p.add_argument("file", metavar="FILE", help="a tree file, .yaml or .xml")
    p.add_argument("--to", choices=("xml", "yaml"), required=True)
    p.add_argument("--out", metavar="FILE", help="write here instead of standard output")
    p.add_argument("--with-includes", action="store_true",
                   help="also convert the included files, written beside --out under their include paths")
    add_tree_options(p)
    p.set_defaults(func=cmd_convert)

    p = sub.add_parser("run", help="tick a tree to completion (in MuJoCo by default)")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a blackboard entry (repeatable)")
    add_preset_argument(p)
    add_tree_options(p)
    p.add_argument("--rate", type=tick_rate, default=50.0, metavar="HZ", help="tick rate, 0.1..10000 (default 50)")
    p.add_argument("--log", metavar="PATH", help="write the flight recorder's JSON Lines log here")
    p.add_argument("--record", metavar="PATH.mcap",
                   help="record the run (tree, blackboard, robot state) as MCAP, for Foxglove and replay")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the simulated scene")
    add_robot_argument(p, backend_names(), _default_robot(), "the robot (backend; remote: a driver and vision on "
                                                             "the zenoh bus)", checked=False)
    p.add_argument("--publish", action="store_true", help="publish the tree status on the zenoh bus")
    p.add_argument("--groot2", type=port_number, nargs="?", const=1667, metavar="PORT",
                   help="serve the running tree to Groot2's monitor on PORT and PORT+1 (default 1667) of 127.0.0.1")
    p.add_argument("--groot2-listen", metavar="ADDRESS",
                   help="serve Groot2 on ADDRESS instead (0.0.0.0: every interface): every host that reaches it "
                        "reads the tree and every blackboard entry, with no authentication")
    p.add_argument("--debug", action="store_true",
                   help="take breakpoints, steps and subtree reloads from the bus (`bt-runtime debug`); with --publish")
    p.add_argument("--break", dest="breakpoints", action="append", default=[], metavar="NODE",
                   help="with --debug: pause before NODE (a path or its end) starts, from the first tick (repeatable)")
    p.add_argument("--realtime", action="store_true",
                   help="hold a simulated run to wall time (to watch it live); default: as fast as it goes")
    p.add_argument("--time-limit", type=positive_number, metavar="S", help="stop (and fail) after S seconds of runner time")
    from .bus import add_bus_arguments  # the bus options, shared with every command that joins the bus

    add_bus_arguments(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("nodes", help="the node reference (from the registry)")
    p.add_argument("type", nargs="?", help="one node type")
    p.add_argument("--format", choices=("text", "markdown", "json", "btcpp"), default="text",
                   help="btcpp: BT.CPP 4 <TreeNodesModel> XML, for Groot2's node palette")
    p.set_defaults(func=cmd_nodes)

    p = sub.add_parser("schema", help="JSON Schema of tree files, for editors")
    p.add_argument("--out", metavar="FILE")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("replay", help="print a flight log's timeline, or the tree's state at a tick")
    p.add_argument("log", metavar="LOG", help="a JSON Lines flight log, or an MCAP recording (run --record)")
    p.add_argument("--tick", type=int, metavar="N", help="show the tree and blackboard after tick N")
    p.add_argument("--view", action="store_true", help="scrub the run in the web view")
    p.add_argument("--port", type=port_number, default=8765, help="web view port (with --view)")
    p.set_defaults(func=cmd_replay)

    from .debug import register as register_debug

    register_debug(sub)
    for ep in entry_points(group="bt_runtime.commands"):
        try:
            register = ep.load()
        except ModuleNotFoundError as exc:
            if exc.name != ep.value.split(":")[0]:
                print(f"warning: commands of {ep.name} not loaded: {exc}", file=sys.stderr)
            continue
        register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # how it was called (what a generated document says made it)
    args.command_line = " ".join(["bt-runtime", *map(shlex.quote, sys.argv[1:] if argv is None else argv)])
    try:
        code: int = args.func(args)  # the subcommand's (set_defaults(func=...))
        return code
    except UserError as exc:
        print(printable_lines(f"error: {exc}" if not isinstance(exc, TreeError) else str(exc)), file=sys.stderr)
        return exc.exit_code
    except OSError as exc:  # a file or device the user named, not found or not usable
        where = exc.filename2 or exc.filename
        print(f"error: {where}: {exc.strerror}" if where else f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
