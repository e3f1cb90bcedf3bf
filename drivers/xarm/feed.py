"""`WaypointFeed`: motions as blended `set_position` commands in mode 0 (the thesis' way on the xArm).

The path (timed by `execution.time_path`: its speeds become the waypoints') is checked (workspace,
speeds, joints and self-collision from the arm's joints), thinned into
waypoints (`drivers.xarm.waypoints`) and fed while the controller's command cache holds fewer than
`max_queued`, counted with a synchronous `get_cmdnum` (a report may predate the last sends). The
controller plans between waypoints itself, so reports are not compared with targets while it runs;
instead, a cache that grows by more than this driver sent means another program queues moves too.
`stop()` pauses (state 3: the controller decelerates along its path), waits for rest, then drops the
queue (state 4) and makes the arm ready (state 0). An interruption ends the motion at once: the queue is
dropped (state 4) when commands still reach the controller, so that a resume by anyone moves nothing.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..execution import TcpTrajectory, check_trajectory
from ..robot import Interrupted, Motion, RobotError
from .gripper_worker import GripperFollower
from .sdk import MOVING_STATES, Mode, State
from .waypoints import Thinning, Waypoint, to_waypoints

if TYPE_CHECKING:
    from .robot import XArmRobot

log = logging.getLogger("drivers.xarm")

POLL_S = 0.005        # while the cache is full
WAIT_POLL_S = 0.02    # while the controller finishes the last moves (each look is a round trip)


@dataclass(frozen=True)
class FeedPlan:
    """The waypoints of a checked path."""

    waypoints: list[Waypoint]
    path: TcpTrajectory

    @property
    def duration(self) -> float:
        return self.path.duration


class WaypointFeed:
    """Mode 0: the controller's command cache, kept at most `robot.max_queued` deep; paths thinned into
    waypoints by `thinning`."""

    mode = Mode.POSITION

    def __init__(self, robot: XArmRobot, thinning: Thinning):
        self.robot, self.thinning = robot, thinning

    def prepare(self, path: TcpTrajectory, joints: np.ndarray) -> FeedPlan:
        """The waypoints for `path` (timed by `time_path`), checked from the arm's `joints` (TrajectoryRefused:
        nothing moves)."""
        check_trajectory(path, self.robot.limits, q_start=joints)
        return FeedPlan(to_waypoints(path, self.robot.limits, self.thinning), path)

    def run(self, motion: Motion, plan: FeedPlan) -> None:
        """Feed the waypoints, then wait for the controller to finish them (in the motion thread)."""
        robot = self.robot
        robot.targets_unknown(True)
        try:
            self._feed(motion, plan)
        except Interrupted:
            if robot.link_up():
                self._drop_queue()
            self._settled_where_it_is()
            raise
        except Exception:
            self._stop_after_failure()
            self._settled_where_it_is()
            raise
        finally:
            robot.targets_unknown(False)

    def _feed(self, motion: Motion, plan: FeedPlan) -> None:
        robot, waypoints, path = self.robot, plan.waypoints, plan.path
        follow = GripperFollower(robot.gripper_worker, path)
        total = max(len(waypoints), 1)
        sent = 0
        queue = _QueueWatch(robot)
        for wp in waypoints:
            while queue.check(robot.queued(), sent) >= robot.max_queued and not robot.cancelled.is_set():
                robot.check_running()
                time.sleep(POLL_S)
            if robot.cancelled.is_set():
                break
            robot.check_running()
            robot._check(robot._api.set_position(**wp.set_position_kwargs()), "set_position")
            sent += 1
            motion.progress = max(sent - queue.check(robot.queued(), sent), 0) / total
        after, _, _ = robot.reported()
        timeout = time.monotonic() + 3.0 * path.duration + 5.0
        while not robot.cancelled.is_set():
            robot.check_running()
            cmdnum = queue.check(robot.queued(), sent)
            reports, state, _ = robot.reported()
            finished = max(sent - cmdnum, 0)
            motion.progress = finished / total
            if finished:
                follow.update(waypoints[finished - 1].t)
            if reports > after + 1 and cmdnum == 0 and state not in MOVING_STATES and sent == len(waypoints):
                robot.commanded = (path.position[-1], path.orientation[-1])
                return
            if time.monotonic() > timeout:
                raise RobotError(f"the xArm did not finish the waypoints in {3.0 * path.duration + 5.0:.1f} s")
            time.sleep(WAIT_POLL_S)
        robot.check_running()   # a stop after someone else's pause must not end in this driver's set_state(0)
        self.pause_and_flush()
        self._settled_where_it_is()

    def pause_and_flush(self) -> None:
        """Pause (the controller decelerates along its path), wait for rest, then drop the queued moves."""
        robot = self.robot
        with robot.own_change():
            robot.set_state(State.PAUSED)
            lim = robot.limits
            if not robot.wait_still(timeout=2.0 * lim.max_tcp_speed / lim.max_tcp_acc + 1.0):
                log.warning("the xArm was still moving when its paused queue was dropped")
            robot.set_state(State.STOPPED)
            robot.set_state(State.START)

    def _drop_queue(self) -> None:
        """Someone else paused, stopped or reconfigured the arm: drop what is queued (state 4), never resume."""
        try:
            self.robot.set_state(State.STOPPED)
        except Exception:  # noqa: BLE001 - the interruption is what the motion reports
            log.exception("dropping the xArm's queue after an interruption")

    def _stop_after_failure(self) -> None:
        """A failed feed must not leave the arm moving: the controller flushes its queue and stops."""
        robot = self.robot
        if not robot.link_up():
            log.error("the xArm connection is lost: the arm's own controller holds or finishes its motion")
            return
        try:
            self.pause_and_flush()
        except Exception:  # noqa: BLE001 - last resort below
            log.exception("stopping the xArm after a failed motion")
            self._drop_queue()

    def _settled_where_it_is(self) -> None:
        """The arm rests wherever the controller stopped it: that is where the next motion starts."""
        robot = self.robot
        try:
            robot.commanded = robot._read_pose()
        except RobotError:
            log.warning("the xArm's pose could not be read after its motion ended")


class _QueueWatch:
    """Tells this driver's queued moves from another program's: the cache may shrink as moves finish,
    but never grow by more than this driver sent since it last looked."""

    def __init__(self, robot: XArmRobot):
        self.robot = robot
        self.last_cmdnum, self.last_sent = 0, 0

    def check(self, cmdnum: int, sent: int) -> int:
        """`cmdnum` (read synchronously) after `sent` moves of this driver's; an interruption if it grew more."""
        grown = cmdnum - self.last_cmdnum - (sent - self.last_sent)
        self.last_cmdnum, self.last_sent = cmdnum, sent
        if grown > 0:
            self.robot.interrupt("foreign", f"another program is queueing moves on the xArm: its command cache "
                                            f"grew by {grown} more than this driver sent")
            self.robot.check_running()
        return cmdnum
