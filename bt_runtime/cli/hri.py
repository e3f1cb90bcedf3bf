"""`bt-runtime hri list | confirm ID | refuse ID [--reason TEXT]`: answer running trees' human requests
over the bus.

`list` asks every runner on the bus for its pending requests. `confirm` and `refuse` check that the
request is pending, publish the answer and wait for the runner's closing notice: exit 0 when the answer
was taken, 1 when the request closed otherwise first (expired, withdrawn, answered by someone else),
2 for an id no runner has pending.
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
from ..bus.session import Bus, BusConfig, BusTimeout
from ..core.registry import did_you_mean
from ..util.errors import EXIT_FAILURE, EXIT_OK, UserError
from .bus import add_bus_arguments

_ACCEPTED = {"confirm": "confirmed", "refuse": "refused"}
ASK_AGAIN_S = 0.25


def pending_requests(bus: Any, timeout: float) -> list[dict[str, Any]]:
    """Pending requests of every runner that answers within `timeout` s, oldest deadline first. Asked
    again every ASK_AGAIN_S until one answers: a session just opened reaches a runner connected to a third
    one (an emulator's or a router's) only once the runner's queryable has been announced to it."""
    deadline = time.monotonic() + timeout
    replies: list[dict[str, Any]] = []
    while not replies and time.monotonic() < deadline:
        try:
            replies = bus.query(bus.keys.hri_request, timeout=min(ASK_AGAIN_S, max(deadline - time.monotonic(), 0.01)),
                                kind="reply", every=True)
        except BusTimeout:
            replies = []
    found = []
    for reply in replies:
        for item in reply.get("result") or [] if reply.get("ok") else []:
            try:
                found.append(messages.validate(item))
            except messages.MessageError as exc:
                print(f"warning: ignored a malformed pending request: {exc}", file=sys.stderr)
    return sorted(found, key=lambda r: r.get("left", 0.0))


def _describe(req: dict[str, Any]) -> str:
    action = f"  [{req['action']}]" if req.get("action") else ""
    left = f"  ({req['left']:.0f} s left)" if isinstance(req.get("left"), (int, float)) else ""
    return f"{req['id']}  {req['prompt']}{action}{left}"


def _list(args: argparse.Namespace) -> int:
    with Bus(BusConfig.from_options(vars(args))) as bus:
        found = pending_requests(bus, args.timeout)
    for req in found:
        print(_describe(req))
    if not found:
        print(f"no pending requests on {BusConfig.from_options(vars(args)).keys.prefix}", file=sys.stderr)
    return EXIT_OK


def _answer(args: argparse.Namespace, answer: str) -> int:
    with Bus(BusConfig.from_options(vars(args))) as bus:
        ids = [r["id"] for r in pending_requests(bus, args.timeout)]
        if args.id not in ids:
            hint = did_you_mean(args.id, ids) + (f"; pending: {', '.join(ids)}" if ids else "; none is pending")
            raise UserError(f"no pending request '{args.id}' on {bus.keys.prefix}{hint}")
        notices: queue.Queue[dict[str, Any]] = queue.Queue()
        bus.subscribe(bus.keys.hri_response, lambda m: notices.put(m) if m["id"] == args.id and "closed" in m
                      else None, kind="hri.response")
        by = f"terminal on {socket.gethostname()}"
        fields = {"reason": args.reason} if getattr(args, "reason", None) else {}
        bus.put(bus.keys.hri_response, messages.message("hri.response", id=args.id, answer=answer, by=by, **fields))
        try:
            notice = notices.get(timeout=args.timeout)
        except queue.Empty:
            print(f"answer sent, but the runner did not acknowledge it within {args.timeout:g} s", file=sys.stderr)
            return EXIT_FAILURE
    if notice["closed"] == _ACCEPTED[answer] and notice.get("by") == by:
        print(f"request {args.id} {notice['closed']}")
        return EXIT_OK
    print(f"request {args.id} was {notice['closed']} before your answer arrived; it was ignored", file=sys.stderr)
    return EXIT_FAILURE


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("hri", help="answer the human requests of running trees (over the bus)")
    what = p.add_subparsers(dest="hri_command", metavar="ACTION", required=True)

    def sub(name: str, help: str, handler: Callable[[argparse.Namespace], int]) -> argparse.ArgumentParser:
        q: argparse.ArgumentParser = what.add_parser(name, help=help)
        add_bus_arguments(q)
        q.add_argument("--timeout", type=float, default=2.0, metavar="S",
                       help="how long to wait for the runners' replies (default 2 s)")
        q.set_defaults(func=handler)
        return q

    sub("list", "the pending requests of every tree on the bus", _list)
    sub("confirm", "confirm a request (the person did what was asked)",
        lambda a: _answer(a, "confirm")).add_argument("id", metavar="ID", help="the request id (see `hri list`)")
    q = sub("refuse", "refuse a request", lambda a: _answer(a, "refuse"))
    q.add_argument("id", metavar="ID", help="the request id (see `hri list`)")
    q.add_argument("--reason", metavar="TEXT", help="why (shown as the node's feedback)")
