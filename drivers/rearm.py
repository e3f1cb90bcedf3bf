"""An operator re-arms an interrupted arm: service "rearm" (`bt-runtime run --on-interrupt ask`).

When the arm stops obeying the driver in the middle of a motion (someone paused or stopped it, another
program commanded it, the link was lost: `drivers.robot.Interrupted`), a MotionLeaf with this service
does not fail: it asks the person through the HRI channel (`bt-runtime hri confirm ID`, the live view)
to make the cell safe and confirm, and says so in its feedback; on "confirm" the robot is re-armed
(`Robot.recover()`, off the tick thread) and the interrupted step goes on from where the arm is; on
"refuse" or no answer within the timeout the node fails. The driver itself never re-arms.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from bt_runtime.hri.channel import CONFIRMED
from bt_runtime.nodes.base import NodeFailure

REARM_TIMEOUT_S = 3600.0   # runner seconds the request stays open

_RECOVERY = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rearm")


class OperatorReArm:
    """Service "rearm": asks the person to re-arm the arm when a motion was interrupted."""

    def __init__(self, timeout: float = REARM_TIMEOUT_S):
        self.timeout = timeout

    def ask(self, context: Any, robot: Any, why: str, node: str) -> OperatorRequest:
        """Open the request (through the context's "hri" service) for the interruption `why`."""
        return OperatorRequest(context.service("hri"), robot, why, node, self.timeout)


class OperatorRequest:
    """One interruption's request: open until the person confirms (then the robot is re-armed) or refuses."""

    def __init__(self, hri: Any, robot: Any, why: str, node: str, timeout: float):
        self._hri, self._robot, self._why, self._node, self._timeout = hri, robot, why, node, timeout
        self._recovering: Future | None = None
        self._open()

    def _open(self, problem: str = "") -> None:
        self._request = self._hri.request(
            f"The arm stopped obeying: {self._why}.{problem} Make the cell safe and release the pause or stop, then "
            "confirm to re-arm the arm and go on; refuse to end the task.", self._timeout, node=self._node)

    def waiting_for(self) -> str:
        """What the node waits for, for its feedback."""
        if self._recovering is not None:
            return "re-arming the arm (the operator confirmed)"
        rid = self._request.id
        return f"waiting for the operator to re-arm the arm (`bt-runtime hri confirm {rid}`): {self._why}"

    def rearmed(self) -> bool:
        """True once the person confirmed and the robot was re-armed; a failed re-arm asks again; NodeFailure
        when the person refused or did not answer in time."""
        if self._recovering is not None:
            if not self._recovering.done():
                return False
            failure, self._recovering = self._recovering.exception(), None
            if failure is None:
                return True
            self._open(f" Re-arming failed: {failure}.")
            return False
        req = self._hri.get(self._request.id)
        if req.pending:
            return False
        if req.state == CONFIRMED:
            self._recovering = _RECOVERY.submit(self._robot.recover)
            return False
        raise NodeFailure(f"the arm was not re-armed (request {req.id} {req.state}"
                          f"{': ' + req.reason if req.reason else ''}): {self._why}")

    def withdraw(self, reason: str) -> None:
        """The node was halted: the request is withdrawn (a re-arm already under way completes)."""
        self._hri.withdraw(self._request.id, reason)
