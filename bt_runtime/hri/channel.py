"""The human-in-the-loop channel: requests to a person, answered "confirm" or "refuse".

A request has an id, a prompt, a deadline on the runner's clock and optionally a machine-readable
`action` (`VERB:OBJECT`, e.g. `uncap:bottle_a`, `cap:glass`, `take:glass`) that a simulated person can
perform. The first answer closes it; a request nobody answered in time expires; the tree may withdraw it.
Any later answer (to a closed request, a repeat of the accepted answer, or an unknown id) is ignored with
a logged warning.

`HriChannel` works in one process; given a bus (`bt_runtime.bus.session.Bus` or `LocalBus`) it also publishes
each request on `<prefix>/hri/request`, takes answers from `<prefix>/hri/response`, publishes a closing
notice there when a request closes (so views drop it), and answers queries on `<prefix>/hri/request`
with the pending requests (`bt-runtime hri list`). docs/hri.md has the messages.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import re
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from ..bus import messages
from ..core.backend import service_provider
from ..core.clock import Clock

log = logging.getLogger("bt_runtime.hri")

PENDING, CONFIRMED, REFUSED, EXPIRED, WITHDRAWN = "pending", "confirmed", "refused", "expired", "withdrawn"
_CLOSED_BY_ANSWER = {"confirm": CONFIRMED, "refuse": REFUSED}
_ACTION = re.compile(r"^([a-z_]+):([A-Za-z0-9_]+)$")
HISTORY = 1000  # closed requests remembered (to tell a stale answer from an unknown id, and for HumanConfirmed)


def parse_action(action: str) -> tuple[str, str]:
    """`"uncap:bottle_a"` -> `("uncap", "bottle_a")`; ValueError for anything not VERB:OBJECT."""
    match = _ACTION.match(action) if isinstance(action, str) else None
    if match is None:
        raise ValueError(f"action must look like VERB:OBJECT (e.g. uncap:bottle_a), got {action!r}")
    return match.group(1), match.group(2)


@dataclass(frozen=True)
class Request:
    """A request as the channel last knew it (a snapshot: ask the channel again for news)."""

    id: str
    prompt: str
    timeout: float
    deadline: float  # runner-clock time
    action: str | None = None
    node: str | None = None
    state: str = PENDING
    reason: str = ""  # why it was refused, expired or withdrawn
    by: str = ""  # who answered

    @property
    def pending(self) -> bool:
        return self.state == PENDING


class HriChannel:
    """Requests and answers, thread-safe (answers arrive in bus threads, the tree polls in its own).

    `bus`, when given, carries the requests and answers over zenoh; with `owns_bus` the channel closes it.
    """

    def __init__(self, clock: Clock, bus: Any = None, owns_bus: bool = False):
        self.clock = clock
        self.token = uuid.uuid4().hex[:6]  # ids of other runs (and other runners on the bus) never collide
        self._count = itertools.count(1)
        self._requests: OrderedDict[str, Request] = OrderedDict()
        self._lock = threading.Lock()
        self._bus = bus
        self._owns_bus = owns_bus
        self._listeners: list[Callable[[Request], None]] = []
        self._declared = [] if bus is None else [
            bus.subscribe(bus.keys.hri_response, self._on_response, kind="hri.response"),
            bus.queryable(bus.keys.hri_request, self._on_list)]

    def add_listener(self, fn: Callable[[Request], None]) -> None:
        """Call `fn(request)` when a request opens and when it closes (in the thread that did it)."""
        self._listeners = [*self._listeners, fn]

    def remove_listener(self, fn: Callable[[Request], None]) -> None:
        """Stop calling `fn` (added by `add_listener`)."""
        self._listeners = [f for f in self._listeners if f != fn]

    def _notify(self, req: Request) -> None:
        for fn in self._listeners:
            fn(req)

    # -- the tree's side ----------------------------------------------------------------------------------
    def request(self, prompt: str, timeout: float, action: str | None = None, node: str | None = None) -> Request:
        """Open a request answerable for `timeout` seconds of runner time."""
        if action is not None:
            parse_action(action)
        now = self.clock.now()
        req = Request(id=f"{self.token}-{next(self._count)}", prompt=prompt, timeout=float(timeout),
                      deadline=now + float(timeout), action=action, node=node)
        with self._lock:
            self._requests[req.id] = req
            while len(self._requests) > HISTORY and not next(iter(self._requests.values())).pending:
                self._requests.popitem(last=False)
        log.info("request %s: %s%s (%g s)", req.id, prompt, f" [{action}]" if action else "", timeout)
        self._notify(req)
        if self._bus is not None:
            self._publish(self._bus.keys.hri_request, self._request_message(req, now))
        return req

    def get(self, request_id: str) -> Request | None:
        """The request's current state (expired ones closed first), None for an id never issued here."""
        self._expire_due()
        with self._lock:
            return self._requests.get(request_id)

    def pending(self) -> list[Request]:
        """Open requests, oldest first."""
        self._expire_due()
        with self._lock:
            return [r for r in self._requests.values() if r.pending]

    def withdraw(self, request_id: str, reason: str = "withdrawn by the tree") -> bool:
        """Close a pending request without an answer (the asking node was halted); False if not pending."""
        return self._close(request_id, WITHDRAWN, reason, "")

    # -- the person's side --------------------------------------------------------------------------------
    def answer(self, request_id: str, answer: str, reason: str = "", by: str = "") -> bool:
        """Confirm or refuse a pending request. True if accepted; an answer for a closed or unknown request
        is ignored with a warning and gives False."""
        if answer not in _CLOSED_BY_ANSWER:
            raise ValueError(f"answer must be 'confirm' or 'refuse', got {answer!r}")
        self._expire_due()
        return self._close(request_id, _CLOSED_BY_ANSWER[answer], reason, by, answer=answer)

    def close(self) -> None:
        """Withdraw what is still pending; close the bus if the channel opened it."""
        for req in self.pending():
            self.withdraw(req.id, "the run ended")
        for entity in self._declared:
            entity.undeclare()
        if self._owns_bus:
            self._bus.close()
        self._declared, self._bus = [], None

    # -- internals ----------------------------------------------------------------------------------------
    def _close(self, request_id: str, state: str, reason: str, by: str, answer: str | None = None) -> bool:
        closed = None
        with self._lock:
            req = self._requests.get(request_id)
            if req is not None and req.pending:
                closed = self._requests[request_id] = dataclasses.replace(req, state=state, reason=reason, by=by)
        if closed is None:
            if answer is not None:
                log.warning("ignored %s", _ignored(request_id, answer, req))
            return False
        log.info("request %s %s%s%s", request_id, state, f" by {by}" if by else "", f": {reason}" if reason else "")
        self._notify(closed)
        if self._bus is not None:
            self._publish(self._bus.keys.hri_response, messages.message(
                "hri.response", id=request_id, answer="confirm" if state == CONFIRMED else "refuse", closed=state,
                reason=reason, by=by))
        return True

    def _expire_due(self) -> None:
        now = self.clock.now()
        with self._lock:
            due = [r for r in self._requests.values() if r.pending and now >= r.deadline]
        for req in due:
            self._close(req.id, EXPIRED, f"no answer within {req.timeout:g} s", "")

    def _publish(self, key: str, msg: dict[str, Any]) -> None:
        try:
            self._bus.put(key, msg)
        except zenoh.ZError as exc:  # the session closed under us (the run is ending): the request stands closed
            log.warning("could not publish on %s: %s", key, exc)

    def _request_message(self, req: Request, now: float) -> dict[str, Any]:
        # on the wire `deadline` is wall time (the views count down with it); `left` is runner seconds
        return messages.message("hri.request", id=req.id, prompt=req.prompt,
                                deadline=time.time() + (req.deadline - now), timeout=req.timeout,
                                left=max(0.0, req.deadline - now), action=req.action, node=req.node)

    def _on_response(self, msg: dict[str, Any]) -> None:
        if "closed" in msg:
            return  # a channel's closing notice (ours or another runner's), not a person's answer
        if not msg["id"].startswith(f"{self.token}-"):
            log.debug("answer to %s: not a request of this run", msg["id"])
            return
        reason, by = msg.get("reason"), msg.get("by")
        self.answer(msg["id"], msg["answer"], reason if isinstance(reason, str) else "",
                    by if isinstance(by, str) else "bus")

    def _on_list(self, _query: dict[str, Any] | None) -> dict[str, Any]:
        now = self.clock.now()
        return messages.message("reply", ok=True, result=[self._request_message(r, now) for r in self.pending()])


def _ignored(request_id: str, answer: str, req: Request | None) -> str:
    if req is None:
        return f"an answer ({answer}) to unknown request {request_id}"
    if _CLOSED_BY_ANSWER[answer] == req.state:
        return f"a duplicate answer ({answer}) to request {request_id}, already {req.state}"
    return f"a stale answer ({answer}) to request {request_id}, already {req.state}" + \
        (f" ({req.reason})" if req.reason else "")


@service_provider(provides=("hri",), requires=("bus",))
def provide(backend: Any, options: dict[str, Any]) -> None:
    """Service provider (entry point `hri` of `bt_runtime.services`): adds services["hri"], on the bus when
    the backend has one (service "bus": `run --publish` or `--robot remote`), otherwise in-process. A simulated
    person, where there is a simulator, is attached by drivers' own provider (`sim_human`)."""
    backend.services["hri"] = HriChannel(backend.clock, backend.services.get("bus"))
