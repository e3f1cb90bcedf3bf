"""Human-in-the-loop node types: `AskHuman` (ask and wait for the answer) and `HumanConfirmed`.

Both use the backend's "hri" service, a `bt_runtime.hri.channel.HriChannel`.
"""

from __future__ import annotations

import math
from typing import Any

from py_trees.common import Status

from ..core.registry import MAX_SECONDS, Param, register_node
from ..hri.channel import CONFIRMED, EXPIRED, REFUSED, parse_action
from .base import Leaf, NodeArgs, NodeFailure


def _full_action(action: str, obj: str | None) -> str:
    """VERB:OBJECT from `action` and, when it is given apart, `obj`."""
    if obj is None:
        return action
    if not isinstance(action, str) or ":" in action:
        raise ValueError(f"with object, action must be a bare VERB (e.g. uncap), got {action!r}")
    return f"{action}:{obj}"


def _check_action(params: dict[str, Any]) -> list[str]:
    action, obj = params.get("action"), params.get("object")
    if isinstance(action, str) and not action.startswith("{") and not (isinstance(obj, str) and obj.startswith("{")):
        try:
            parse_action(_full_action(action, obj))
        except ValueError as exc:
            return [str(exc)]
    return []


@register_node("AskHuman", kind="action", check=_check_action, doc="Asks a person and is running until they answer: "
               "success on confirm, failure on refusal or timeout; a halt withdraws the request.", params=[
    Param("prompt", "string", required=True, doc="what the person is asked, as shown to them"),
    Param("timeout", "number", default=60.0, minimum=0, maximum=MAX_SECONDS,
          doc="seconds of runner time to wait for an answer"),
    Param("action", "string", doc="what is asked as VERB:OBJECT, for a simulated person: uncap:bottle_a, "
                                  "cap:glass, uncap:glass, take:glass; or only the VERB, with `object`"),
    Param("object", "string", doc="the OBJECT of `action` given apart (action: uncap, object: \"{bottle}\")"),
    Param("out", "string", direction="out", doc="the entry receiving the request id (for HumanConfirmed)")])
class AskHuman(Leaf):
    """Publishes a request when it starts and is running until it is answered: success on confirm, failure
    on refusal or timeout. Halting it withdraws the request."""

    needs = ("hri",)

    def __init__(self, args: NodeArgs):
        super().__init__(args)
        self.request_id: str | None = None

    def initialise(self) -> None:
        self.request_id = None
        action = self.p("action") if self.has("action") else None
        if action is not None:
            try:
                action = _full_action(action, self.p("object") if self.has("object") else None)
                parse_action(action)
            except ValueError as exc:
                raise NodeFailure(str(exc)) from None
        timeout = float(self.p("timeout"))
        req = self.service("hri").request(str(self.p("prompt")), timeout, action=action, node=self.name)
        self.request_id = req.id
        if self.has("out"):
            self.write("out", req.id)

    def update(self) -> Status:
        req = self.service("hri").get(self.request_id)
        if req.state == CONFIRMED:
            self.feedback_message = f"confirmed{' by ' + req.by if req.by else ''}"
            return Status.SUCCESS
        if req.pending:
            self.feedback_message = f"waiting for a person ({math.ceil(req.deadline - self.now())} s left): {req.prompt}"
            return Status.RUNNING
        if req.state == REFUSED:
            self.feedback_message = f"refused{' by ' + req.by if req.by else ''}" + \
                (f": {req.reason}" if req.reason else "")
        elif req.state == EXPIRED:
            self.feedback_message = f"no answer within {req.timeout:g} s: {req.prompt}"
        else:
            self.feedback_message = f"request {req.state}: {req.reason}"
        return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.request_id is not None:
            if self.service("hri").withdraw(self.request_id, f"{self.name} was halted"):
                self.feedback_message = "halted: request withdrawn"
            self.request_id = None


@register_node("HumanConfirmed", kind="condition", params=[
    Param("request", "string", required=True, doc="the request id, usually \"{key}\" of AskHuman's out")])
class HumanConfirmed(Leaf):
    """Success once the request was confirmed; failure while it is pending and after a refusal or timeout."""

    needs = ("hri",)

    def update(self) -> Status:
        request_id = str(self.p("request"))
        req = self.service("hri").get(request_id)
        if req is None:
            self.feedback_message = f"no request '{request_id}'"
            return Status.FAILURE
        self.feedback_message = f"request {request_id} {req.state}"
        return Status.SUCCESS if req.state == CONFIRMED else Status.FAILURE
