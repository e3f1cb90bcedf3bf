"""The xArm gripper's own thread (`GripperWorker`) and the follower that hands it a trajectory's gripper
column (`GripperFollower`), for `drivers.xarm.robot.XArmRobot`.

Gripper I/O is RS-485 round trips through the controller: the worker sends the newest command and
watches it (arrival, a stall that means a grasp, a fault, a timeout), and while a servo stream runs it
talks to the controller only in the slot right after a servo command (`robot._side_slot`), so it never
delays one.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Any

import numpy as np

from .. import gripper
from ..execution import TcpTrajectory
from ..robot import Motion
from .errors import check

log = logging.getLogger("drivers.xarm")

GRIPPER_STROKE_S = 1.5        # about the time a full stroke takes (an estimate for Motion.duration)
GRIPPER_TOLERANCE = 5.0       # vendor units
GRIPPER_STALL_S = 0.3         # no progress for this long: the fingers hold an object (done)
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


class GripperWorker:
    """The gripper's own thread: it sends the newest command and watches it (arrival, grasp, fault,
    timeout), in the servo stream's slots while one runs."""

    def __init__(self, robot: Any):
        self.robot = robot
        self._commands: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="xarm-gripper", daemon=True)
        self._thread.start()

    def command(self, position: float) -> Motion:
        """Send `position` (the newest command wins); its Motion ends on arrival, a grasp, a fault or timeout."""
        motion = Motion(duration=abs(position - self.robot._gripper) / gripper.OPEN * GRIPPER_STROKE_S)
        self._commands.put((position, motion))
        return motion

    def close(self) -> None:
        self._commands.put(None)
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        current: tuple[float, Motion, float] | None = None     # target, motion, start position
        watch = _Watch()
        while True:
            timeout = None if current is None else GRIPPER_POLL_S
            try:
                item = self._commands.get(timeout=timeout)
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
                    if current is not None and current[1].running:
                        current[1].status = "stopped"
                    current = (item[0], item[1], self.robot._gripper)
                    self._send(item[0])
                    watch = _Watch()
                if current is not None and not self._poll(current, watch):
                    current = None
            except Exception as exc:  # noqa: BLE001 - the gripper motion ends with the cause, the thread goes on
                log.warning("xArm gripper: %s", exc)
                if current is not None and current[1].running:
                    current[1].status, current[1].error = "error", f"xArm gripper: {exc}"
                current = None

    def _send(self, position: float) -> None:
        self.robot._side_slot()
        # no_check: the target register only (one RS-485 round trip); faults show in the next poll
        ret = self.robot._api.set_gripper_position(position, wait=False, speed=self.robot.gripper_speed,
                                                   auto_enable=True, wait_motion=False, no_check=True)
        check(ret, f"set_gripper_position({position:g})")

    def _poll(self, current: tuple[float, Motion, float], watch: _Watch) -> bool:
        """One look at the gripper; False once its motion has ended."""
        target, motion, start_pos = current
        if not motion.running:
            return False
        if self.robot._streaming:   # a poll is two RS-485 round trips: none while a stream runs
            watch.start = watch.last_change = time.monotonic()   # the timeout counts watched time only
            return True
        self.robot._side_slot()
        code, pos = gripper_reply(self.robot._api.get_gripper_position())
        check(code, "get_gripper_position")
        now = time.monotonic()
        if pos is not None:
            self.robot._gripper = pos
            total = max(abs(target - start_pos), 1e-9)
            motion.progress = float(np.clip(1.0 - abs(target - pos) / total, 0.0, 1.0))
            if watch.stalled(pos, now) or abs(pos - target) <= GRIPPER_TOLERANCE:
                motion.progress, motion.status = 1.0, "done"
                return False
        if now - watch.start > GRIPPER_TIMEOUT_S:
            motion.error, motion.status = f"the gripper did not reach {target:g} in {GRIPPER_TIMEOUT_S} s", "error"
            return False
        return True


class _Watch:
    """When a gripper motion started and when its position last changed (a stall means a grasp)."""

    def __init__(self):
        self.start = self.last_change = time.monotonic()
        self.last: float | None = None

    def stalled(self, position: float, now: float) -> bool:
        if self.last is None or abs(position - self.last) >= 1.0:
            self.last, self.last_change = position, now
        return now - self.last_change > GRIPPER_STALL_S


class GripperFollower:
    """Hands a trajectory's gripper column (if any) to the gripper worker as the motion passes its times."""

    def __init__(self, worker: GripperWorker, path: TcpTrajectory):
        self.worker = worker
        self.times, self.values = path.t, path.gripper
        self.sent = None if path.gripper is None else float(worker.robot._gripper)

    def update(self, t: float) -> None:
        if self.values is None:
            return
        value = float(np.clip(np.interp(t, self.times, self.values), gripper.CLOSED, gripper.OPEN))
        final = t >= self.times[-1]
        if abs(value - self.sent) >= GRIPPER_FOLLOW_STEP or (final and abs(value - self.sent) >= 1.0):
            self.worker.command(value)
            self.sent = value
