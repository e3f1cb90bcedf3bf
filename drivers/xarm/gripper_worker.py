"""The xArm gripper's own thread (`GripperWorker`) and the follower that hands it a trajectory's gripper
column (`GripperFollower`), for `drivers.xarm.robot.XArmRobot`.

Gripper I/O is RS-485 round trips through the controller: the worker sends the newest command and
watches it, and while a servo stream runs it talks to the controller only in the slot right after a
servo command (`robot.side_slot`), so it never delays one. A command ends

- done: on arrival, or on a grasp: the fingers moved towards the target and then stopped short of it;
- error: fingers that do not start within GRIPPER_START_S (re-enabled and sent once more first: a
  gripper that lost its enable, a jammed or unpowered one), a fault (the SDK's bare 102), a timeout;
- interrupted: when the arm stops obeying the driver (the fingers are held where they are).

Progress is as measured, never forced.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import gripper
from ..execution import TcpTrajectory
from ..robot import Motion
from .errors import check

log = logging.getLogger("drivers.xarm")

GRIPPER_STROKE_S = 1.5        # about the time a full stroke takes (an estimate for Motion.duration)
GRIPPER_TOLERANCE = 5.0       # vendor units: arrived
GRIPPER_MOVED = 20.0          # vendor units towards the target: the fingers started
GRIPPER_START_S = 0.5         # watched time for the fingers to start (once more after a re-enable)
GRIPPER_STALL_S = 0.3         # no progress for this long after starting: the fingers hold an object
GRIPPER_TIMEOUT_S = 5.0
GRIPPER_POLL_S = 0.05         # gripper position poll while it moves (none while a servo stream runs)
GRIPPER_FOLLOW_STEP = 20.0    # a trajectory's gripper column is re-sent when it changed this much


def gripper_reply(ret) -> tuple[int, float | None]:
    """`get_gripper_position()` as (code, position): on a gripper fault the SDK returns a bare code (102),
    and `(code, None)` when it could not read the gripper's error register."""
    if isinstance(ret, (list, tuple)):
        code, position = (ret[0], ret[1]) if len(ret) > 1 else (ret[0], None)
    else:
        code, position = ret, None
    return int(code), None if position is None else float(position)


@dataclass
class _Command:
    """One gripper command being watched; times count only while the worker may poll (no stream)."""

    target: float
    motion: Motion
    start: float                         # opening when it was sent
    watched: float = 0.0                 # s of watching so far
    last_look: float = field(default_factory=time.monotonic)
    moved: bool = False                  # moved GRIPPER_MOVED towards the target
    resent: bool = False                 # re-enabled and sent again after not starting
    last_change: float = 0.0             # `watched` when the opening last changed by a unit
    last: float | None = None

    def towards(self, opening: float) -> float:
        """How far the fingers went from the start towards the target (vendor units)."""
        return (opening - self.start) * np.sign(self.target - self.start)


class GripperWorker:
    """The gripper's own thread: it sends the newest command and watches it, in the servo stream's slots
    while one runs."""

    def __init__(self, robot: Any):
        self.robot = robot
        self._commands: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="xarm-gripper", daemon=True)
        self._thread.start()

    def command(self, position: float) -> Motion:
        """Send `position` (the newest command wins); its Motion ends as the module docstring says."""
        motion = Motion(duration=abs(position - self.robot.gripper_opening) / gripper.OPEN * GRIPPER_STROKE_S)
        self._commands.put((position, motion))
        return motion

    def close(self) -> None:
        self._commands.put(None)
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        current: _Command | None = None
        while True:
            try:
                item = self._commands.get(timeout=None if current is None else GRIPPER_POLL_S)
            except queue.Empty:
                item = ...
            if item is None:
                return
            try:
                if item is not ...:
                    while not self._commands.empty():   # only the newest command matters
                        newer = self._commands.get_nowait()
                        if newer is None:
                            return
                        item[1].status = "stopped"
                        item = newer
                    if current is not None and current.motion.running:
                        current.motion.status = "stopped"
                    current = _Command(item[0], item[1], self.robot.gripper_opening)
                    self._send(current.target)
                if current is not None and not self._poll(current):
                    current = None
            except Exception as exc:  # noqa: BLE001 - the gripper motion ends with the cause, the thread goes on
                log.warning("xArm gripper: %s", exc)
                if current is not None and current.motion.running:
                    current.motion.status, current.motion.error = "error", f"xArm gripper: {exc}"
                current = None

    def _send(self, position: float) -> None:
        self.robot.side_slot()
        # no_check: the target register only (one RS-485 round trip); faults show in the next poll
        ret = self.robot._api.set_gripper_position(position, wait=False, speed=self.robot.gripper_speed,
                                                   auto_enable=True, wait_motion=False, no_check=True)
        check(ret, f"set_gripper_position({position:g})")

    def _poll(self, cmd: _Command) -> bool:
        """One look at the gripper; False once its motion has ended."""
        motion, robot = cmd.motion, self.robot
        if not motion.running:
            return False
        now = time.monotonic()
        if robot.streaming:   # a poll is two RS-485 round trips: none while a stream runs, nor counted
            cmd.last_look = now
            return True
        cmd.watched += now - cmd.last_look
        cmd.last_look = now
        interruption = robot.interruption()
        if interruption is not None:
            self._hold(interruption.kind)
            motion.status, motion.error = "interrupted", f"xArm gripper: {interruption.message}"
            return False
        robot.side_slot()
        code, opening = gripper_reply(robot._api.get_gripper_position())
        check(code, "get_gripper_position")
        if opening is None:
            return True
        robot.gripper_opening = opening
        total = max(abs(cmd.target - cmd.start), 1e-9)
        motion.progress = float(np.clip(cmd.towards(opening) / total, 0.0, 1.0))
        if abs(opening - cmd.target) <= GRIPPER_TOLERANCE:
            motion.status = "done"
            return False
        if cmd.last is None or abs(opening - cmd.last) >= 1.0:
            cmd.last, cmd.last_change = opening, cmd.watched
        cmd.moved = cmd.moved or cmd.towards(opening) >= GRIPPER_MOVED
        if cmd.moved and cmd.watched - cmd.last_change > GRIPPER_STALL_S:
            motion.status = "done"   # a grasp: started, then stopped between the start and the target
            return False
        if not cmd.moved and cmd.watched > GRIPPER_START_S:
            if cmd.resent:
                motion.status, motion.error = "error", (
                    f"the gripper did not move towards {cmd.target:g} (it stays at {opening:g}): not enabled, "
                    "jammed or unpowered; check it, then command it again")
                return False
            log.warning("the xArm gripper did not start towards %g: enabling it and sending again", cmd.target)
            check(robot._api.set_gripper_enable(True), "set_gripper_enable(True)")
            self._send(cmd.target)
            cmd.resent, cmd.watched, cmd.last_change = True, 0.0, 0.0
        if cmd.watched > GRIPPER_TIMEOUT_S:
            motion.status, motion.error = "error", f"the gripper did not reach {cmd.target:g} in {GRIPPER_TIMEOUT_S} s"
            return False
        return True

    def _hold(self, kind: str) -> None:
        """The arm stopped obeying: the fingers stay where they are (when commands still reach them)."""
        if kind == "link":
            return
        try:
            code, opening = gripper_reply(self.robot._api.get_gripper_position())
            if code == 0 and opening is not None:
                self._send(opening)
        except Exception:  # noqa: BLE001 - the interruption is what the motion reports
            log.exception("holding the xArm gripper after an interruption")


class GripperFollower:
    """Hands a trajectory's gripper column (if any) to the gripper worker as the motion passes its times."""

    def __init__(self, worker: GripperWorker, path: TcpTrajectory):
        self.worker = worker
        self.times, self.values = path.t, path.gripper
        self.sent = None if path.gripper is None else float(worker.robot.gripper_opening)

    def update(self, t: float) -> None:
        if self.values is None:
            return
        value = float(np.clip(np.interp(t, self.times, self.values), gripper.CLOSED, gripper.OPEN))
        final = t >= self.times[-1]
        if abs(value - self.sent) >= GRIPPER_FOLLOW_STEP or (final and abs(value - self.sent) >= 1.0):
            self.worker.command(value)
            self.sent = value
