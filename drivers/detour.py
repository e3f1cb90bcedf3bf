"""Detours of a straight move that a located object blocks: straight up from the start to a raised
height, across at that height, straight down to the goal, each leg a jerk-limited move from rest to rest
(`execution.plan_move`), the three one trajectory. Raised `RISES` above the higher end in turn, never above
the workspace box; `drivers.motion.straight_move` takes the first the driver accepts."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .execution import TcpTrajectory, plan_move

RISES = (0.05, 0.10, 0.15, 0.25)   # m above the higher of the move's two ends


def detours(start, goal, limits, speed=None, acc=None) -> Iterator[TcpTrajectory]:
    """The raised detours from pose `start` to pose `goal` ((position, quaternion) each), lowest first, planned
    within `limits` (and `speed`, `acc`), whose workspace box bounds their height."""
    (p0, q0), (p1, q1) = ((np.asarray(p, float), np.asarray(q, float)) for p, q in (start, goal))
    top = limits.workspace_max[2]
    base = max(p0[2], p1[2])
    for rise in RISES:
        z = min(base + rise, top)
        if z <= base:
            return
        up, across = (np.array([*p0[:2], z]), q0), (np.array([*p1[:2], z]), q1)
        legs = [plan_move(a, b, limits, speed, acc) for a, b in (((p0, q0), up), (up, across), (across, (p1, q1)))]
        yield _joined(legs)
        if z >= top:
            return


def _joined(legs: list[TcpTrajectory]) -> TcpTrajectory:
    """Moves from rest to rest one after the other as one trajectory (each leg's first sample, the last of
    the leg before, dropped)."""
    t, position, orientation = [legs[0].t], [legs[0].position], [legs[0].orientation]
    for leg in legs[1:]:
        t.append(t[-1][-1] + leg.t[1:])
        position.append(leg.position[1:])
        orientation.append(leg.orientation[1:])
    return TcpTrajectory(np.concatenate(t), np.concatenate(position), np.concatenate(orientation))
