"""The emulator's arm: the MuJoCo cell stepped in wall time, driven by the emulated controller.

`CellArm` is what `Controller` commands: it measures joints and the TCP from the simulation and sets the
joint position servos (with velocity feed-forward, as `SimRobot` does) and the gripper actuator. The MJCF
compensates gravity in the bodies (`gravcomp`) as the controller does; `set_payload` makes the tool's
share follow the payload the controller was given (this cell's model only), so a payload set too low
lets the arm sag under its tool, and an object in the gripper is compensated only by a payload above the
tool's mass.
`PhysicsLoop` runs the control period in a thread paced by the wall clock: the controller computes the
joint command, the cell steps, the simulated wrist camera (when there is one) takes its frame. It also
keeps the TCP speed history that tells when the arm came to rest.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from ... import gripper
from ...robot import RobotState
from ...sim import CONTROL_DT, SimCell
from ...sim.cell import quat_xyzw

TOOL_BODIES = ("link6", "left_finger", "right_finger")   # the bodies that carry the tool in xarm6.xml
FLANGE_KG = 0.2        # link6's own flange disc in xarm6.xml: the arm's, compensated whatever the payload
log = logging.getLogger("drivers.xarm.emulator")

REST_SPEED = 0.002     # m/s: the TCP slower than this counts as at rest
REST_HOLD_S = 0.05     # ... for this long
HISTORY_S = 120.0      # seconds of speed history kept
CATCH_UP_S = 0.5       # a physics thread further behind than this re-bases instead of catching up
LATE_S = 0.1           # a real-time thread later than this is recorded (`late`): the host starved it


class CellArm:
    """The arm and gripper of a `SimCell`, seen and commanded as the controller sees them."""

    def __init__(self, cell: SimCell):
        self.cell = cell
        m = cell.model
        self._kv_over_kp = np.array([-m.actuator_biasprm[i, 2] / m.actuator_gainprm[i, 0] for i in range(6)])
        self._tendon = m.tendon("grip").id
        self._tool = np.array([m.body(name).id for name in TOOL_BODIES])
        self.tool_mass = float(m.body_mass[self._tool].sum()) - FLANGE_KG   # kg: gripper, fingers, camera
        self.reset()

    def reset(self) -> None:
        """Measure afresh after the cell was changed from outside."""
        self._q_prev = self.cell.data.qpos[:6].copy()
        self.refresh()

    def refresh(self) -> None:
        """Take the measurement (after a physics step): readers never see a step half done."""
        d = self.cell.data
        site = d.site("tcp")
        self._measured = (d.qpos[:6].copy(), site.xpos.copy(),
                          quat_xyzw(site.xmat))
        self._gripper = gripper.from_metres(float(d.ten_length[self._tendon]))

    def measured(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joints (6,) rad, TCP position (3,) m and orientation (4,) xyzw, as of the last step."""
        q, position, quat = self._measured
        return q.copy(), position.copy(), quat.copy()

    def state(self) -> RobotState:
        """The measured arm as a RobotState (what the simulated wrist camera's pose is computed from)."""
        q, position, quat = self.measured()
        return RobotState(time=self.cell.time, joints=q, position=position, orientation=quat,
                          gripper=self.gripper_position())

    def set_payload(self, kg: float) -> None:
        """Gravity compensation of the tool's bodies for a payload of `kg` (the flange's own is kept)."""
        self.cell.model.body_gravcomp[self._tool] = max(FLANGE_KG + kg, 0.0) / (FLANGE_KG + self.tool_mass)

    def command(self, q: np.ndarray, dt: float) -> None:
        qd = (q - self._q_prev) / dt
        self.cell.data.ctrl[:6] = q + self._kv_over_kp * qd
        self._q_prev = q.copy()

    def gripper_position(self) -> float:
        """The finger opening in the vendor's units (0 closed .. 850 open), as of the last step."""
        return self._gripper

    def command_gripper(self, units: float) -> None:
        self.cell.data.ctrl[6] = gripper.to_metres(units)


class PhysicsLoop:
    """Steps `controller` and `arm.cell` every CONTROL_DT of wall time in a thread; `after_step()` hooks
    (the simulated camera) run after each step."""

    def __init__(self, arm: CellArm, controller, after_step: list[Callable[[], None]] | None = None):
        self.arm, self.controller = arm, controller
        self.after_step = after_step or []
        self.lock = threading.Lock()     # held while stepping: readers of the cell take it too
        self._speeds: deque[tuple[float, float]] = deque(maxlen=int(HISTORY_S / CONTROL_DT))
        self._commanded: deque[tuple[float, float]] = deque(maxlen=int(HISTORY_S / CONTROL_DT))
        self._stop = threading.Event()
        self.error: BaseException | None = None
        # (monotonic time, s): when the control loop ran more than LATE_S behind real time, and how far. A
        # real controller's loop has a CPU of its own; this one shares the host with the program under test,
        # and starved it no longer emulates one (see XArmEmulator.starved).
        self.late: list[tuple[float, float]] = []
        self._thread = threading.Thread(target=self._run, name="xarm-emulator-physics", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        """Each period runs at its scheduled time: a late thread (a loaded machine) catches up period by
        period, and the controller executes the targets that had arrived by each period's scheduled time,
        as a controller whose real-time loop never stalls would have, instead of jumping to the newest."""
        deadline = time.monotonic()
        _, last, _ = self.arm.measured()
        last_commanded = self.controller.pose.position.copy()
        try:
            while not self._stop.is_set():
                now = deadline
                with self.lock:
                    q = self.controller.control(now, CONTROL_DT)
                    self.arm.command(q, CONTROL_DT)
                    self.arm.cell.step(CONTROL_DT)
                    self.arm.refresh()
                    _, position, _ = self.arm.measured()
                    commanded = self.controller.pose.position.copy()
                    for hook in self.after_step:
                        hook()
                self._speeds.append((now, float(np.linalg.norm(position - last)) / CONTROL_DT))
                self._commanded.append((now, float(np.linalg.norm(commanded - last_commanded)) / CONTROL_DT))
                last, last_commanded = position, commanded
                deadline += CONTROL_DT
                delay = deadline - time.monotonic()
                if delay < -LATE_S and (not self.late or self.late[-1][0] < now - 1.0):
                    self.late.append((now, -delay))
                    log.warning("the emulated controller runs %.0f ms behind real time (a starved host)", -1000 * delay)
                if delay > 0:
                    time.sleep(delay)
                elif delay < -CATCH_UP_S:
                    log.warning("the emulated controller fell %.2f s behind real time: re-based", -delay)
                    deadline = time.monotonic()
        except BaseException as exc:  # noqa: BLE001 - kept for the emulator's owner; the arm stops moving
            self.error = exc
            raise

    def speeds(self, since: float, commanded: bool = False) -> list[tuple[float, float]]:
        """(time, TCP speed m/s) of every control period from `since` (monotonic) on: the simulated arm's,
        or with `commanded` the controller's commanded pose's (what it executes, apart from how the
        simulated servos follow it)."""
        return [(t, v) for t, v in list(self._commanded if commanded else self._speeds) if t >= since]

    def speed(self, periods: int = 3) -> float:
        """The TCP speed (m/s): the least of the last `periods` control periods (0 before any)."""
        return min((v for _, v in list(self._speeds)[-periods:]), default=0.0)

    def rest_time(self, since: float, speed: float = REST_SPEED, hold: float = REST_HOLD_S) -> float | None:
        """The first time at or after `since` (monotonic) from which the TCP stayed slower than `speed` for
        `hold` seconds, or None when it has not come to rest yet."""
        start = None
        for t, v in list(self._speeds):
            if t < since:
                continue
            if v < speed:
                start = t if start is None else start
                if t - start >= hold:
                    return start
            else:
                start = None
        return None

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
