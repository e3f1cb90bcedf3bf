"""`bt-runtime debug break NODE | clear [NODE] | step | resume | reload | state | view`: the debugger of a
tree run with `run --publish --debug`, over the bus (bt_runtime.run.debugger).

Every command finds the debugging trees on the bus (`--tree NAME` when there are several), sends its
command and prints the outcome. `step` waits until the tree pauses again; `reload` waits for the files'
check and exits 2 with the errors (FILE:LINE:COLUMN: ...) when the new files are refused, the tree
running on unchanged. `view` serves the live page with the debugger's buttons.
"""

from __future__ import annotations

import argparse
import queue
import socket
import sys
import time
from collections.abc import Callable
from typing import Any

from ..bus import messages
from ..bus.session import Bus, BusConfig, BusError, BusTimeout
from ..core.registry import did_you_mean
from ..run.debugger import debug_keys
from ..util.errors import EXIT_INVALID, EXIT_OK, UserError
from .bus import add_bus_arguments

ASK_AGAIN_S = 0.25


def debugging_trees(bus: Any, timeout: float) -> dict[str, dict[str, Any]]:
    """tree name -> debugger state, of every running tree whose debugger answers within `timeout` s
    (asked again every ASK_AGAIN_S: a new session reaches the runner once its queryable is announced)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            replies = bus.query(debug_keys(bus.keys, "*")[1], timeout=ASK_AGAIN_S, kind="reply", every=True)
        except BusTimeout:
            replies = []
        found = {r["result"]["tree"]: r["result"] for r in replies
                 if r.get("ok") and isinstance(r.get("result"), dict) and r["result"].get("running")}
        if found or time.monotonic() >= deadline:
            return found


def send(bus: Any, tree: str, op: str, timeout: float, **args: Any) -> dict[str, Any]:
    """Send one command to `tree`'s debugger; its state after it (UserError with the debugger's refusal)."""
    command = messages.message("command", client=f"terminal on {socket.gethostname()}", op=op, args=args)
    try:
        reply = bus.query(debug_keys(bus.keys, tree)[0], command, timeout=timeout, kind="reply")[0]
    except BusError as exc:
        raise UserError(f"the debugger of {tree} did not answer: {exc}") from None
    if not reply["ok"]:
        raise UserError(reply.get("error") or "refused")
    result: dict[str, Any] = reply["result"]
    return result


def _describe(state: dict[str, Any]) -> str:
    where = f"paused before {state['paused']}" if state["paused"] else "running"
    marks = ", ".join(state["breakpoints"]) or "none"
    return f"{state['tree']}: {where}; breakpoints: {marks}"


def _run(args: argparse.Namespace) -> int:
    with Bus(BusConfig.from_options(vars(args))) as bus:
        trees = debugging_trees(bus, args.timeout)
        if args.tree is None and len(trees) == 1:
            tree = next(iter(trees))
        elif args.tree in trees:
            tree = args.tree
        else:
            names = ", ".join(sorted(trees)) or "none"
            what = f"no tree '{args.tree}' is debugging" if args.tree else "which tree? (--tree NAME)"
            hint = did_you_mean(args.tree, trees) if args.tree else ""
            raise UserError(f"{what} on {bus.keys.prefix}{hint}; debugging: {names} (run them with --publish --debug)")
        states: queue.Queue[dict[str, Any]] = queue.Queue()
        bus.subscribe(debug_keys(bus.keys, tree)[1], lambda m: states.put(m.get("result") or {}), kind="reply")
        fields = {"node": args.node} if getattr(args, "node", None) else {}
        state = send(bus, tree, args.debug_command, args.timeout, **fields)
        print(state.pop("note", ""))
        if args.debug_command == "step":
            pauses = state["pauses"]  # the next pause, not the one stepped from
            state = _wait(states, args.timeout, lambda s: s.get("pauses", 0) > pauses or not s.get("running")) or state
        if args.debug_command == "resume" and state["paused"]:
            state = _wait(states, args.timeout, lambda s: not s.get("paused")) or state
        if args.debug_command == "reload":
            request = state["reload"]["id"]
            outcome = _wait(states, args.timeout, lambda s: (s.get("reload") or {}).get("id") == request
                            and s["reload"]["state"] not in ("checking", "checked"))
            if outcome is None:
                print(f"reload {request}: no outcome within {args.timeout:g} s", file=sys.stderr)
                return EXIT_INVALID
            state = outcome
            reload = state["reload"]
            print(f"reload {reload['state']}: {reload['message']}", file=sys.stderr if reload["state"] == "refused"
                  else sys.stdout)
            if reload["state"] == "refused":
                return EXIT_INVALID
        print(_describe(state))
    return EXIT_OK


def _wait(states: queue.Queue[dict[str, Any]], timeout: float,
          done: Callable[[dict[str, Any]], bool]) -> dict[str, Any] | None:
    end = time.monotonic() + timeout
    while (left := end - time.monotonic()) > 0:
        try:
            state = states.get(timeout=left)
        except queue.Empty:
            return None
        if done(state):
            return state
    return None


def _view(args: argparse.Namespace) -> int:
    from ..web import run_view

    with Bus(BusConfig.from_options(vars(args))) as bus:
        return run_view(bus, args.port, allow_hri=args.allow_hri, debug=True)


def register(subparsers: Any) -> None:
    from .argtypes import port_number

    p = subparsers.add_parser("debug", help="breakpoints, steps and subtree reloads in a tree run with --debug")
    what = p.add_subparsers(dest="debug_command", metavar="ACTION", required=True)

    def sub(name: str, help: str) -> argparse.ArgumentParser:
        q: argparse.ArgumentParser = what.add_parser(name, help=help)
        add_bus_arguments(q)
        q.add_argument("--tree", metavar="NAME", help="the tree (when several are debugging)")
        q.add_argument("--timeout", type=float, default=5.0, metavar="S",
                       help="how long to wait for the runner (and, with step and reload, the outcome; default 5 s)")
        q.set_defaults(func=_run)
        return q

    sub("break", "pause before a node starts").add_argument(
        "node", metavar="NODE", help="its path (job/approach/move) or the end of it (move)")
    sub("clear", "remove a breakpoint (every one without NODE)").add_argument("node", metavar="NODE", nargs="?")
    sub("step", "go on until the next node starts (and pause there)")
    sub("resume", "go on")
    sub("reload", "read the tree's subtree files again and swap in what changed, at the next safe point")
    sub("state", "where the tree is paused, its breakpoints, the last reload")
    q = what.add_parser("view", help="the live web page with the debugger's buttons (http://127.0.0.1:PORT/)")
    add_bus_arguments(q)
    q.add_argument("--port", type=port_number, default=8080, help="port on 127.0.0.1 (default 8080; 0 picks a free one)")
    q.add_argument("--allow-hri", action="store_true", help="show buttons that answer human requests too")
    q.set_defaults(func=_view)
