"""The simulated xArm6 (`SimRobot`): follows checked trajectories with the cell's joint position servos.

Every trajectory is timed at the control period (`execution.time_path`), solved by IK once before it
starts (that is the joint-limit check too), and each period the servo target is the interpolated joint position plus
feed-forward of the velocity (kv/kp times the joint velocity, which removes the servo's velocity lag) and
of the acceleration (the arm's inertia times the joint acceleration, over kp: without it the servos
amplified a 2.3 Hz shake by 13 %, 6.4 mm for 5.7 commanded).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .. import gripper, kinematics
from ..execution import Fit, TcpTrajectory, as_path, check_trajectory, plan_move, stop_path, time_path
from ..robot import Limits, Motion, Prepared, Robot, RobotError, RobotState, TrajectoryRefused, pose_gap
from .cell import CONTROL_DT, SimCell, quat_xyzw


class SimRobot(Robot):
    """The simulated xArm6: motions progress only when the cell steps."""

    prepares_ahead = True

    def __init__(self, cell: SimCell, limits: Limits | None = None):
        self.cell = cell
        self.limits = limits or Limits()
        m = cell.model
        self._kv_over_kp = np.array([-m.actuator_biasprm[i, 2] / m.actuator_gainprm[i, 0] for i in range(6)])
        self._kp = np.array([m.actuator_gainprm[i, 0] for i in range(6)])
        self._dof = np.array([m.jnt_dofadr[m.actuator_trnid[i, 0]] for i in range(6)])
        self._tendon = m.tendon("grip").id
        cell.add_controller(self)
        self.reset()

    def reset(self) -> None:
        self._q_cmd = self.cell.data.qpos[:6].copy()
        self._segment: dict | None = None
        self._grip: Motion | None = None
        self._grip_since = 0.0

    # -- Robot interface ----------------------------------------------------------------------------------
    def state(self) -> RobotState:
        d = self.cell.data
        site = d.site("tcp")
        return RobotState(time=float(d.time), joints=d.qpos[:6].copy(), position=site.xpos.copy(),
                          orientation=quat_xyzw(site.xmat), gripper=self._gripper_units(),
                          moving=self._segment is not None)

    def commanded_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The TCP pose the servos are being driven to (where a new trajectory must start)."""
        return kinematics.fk(self._q_cmd)

    def execute(self, trajectory) -> Motion:
        self._refuse_if_moving()
        return self.start(self.prepare(trajectory))

    def prepare(self, trajectory) -> Prepared:
        """Time `trajectory` at the control period (`time_path`), check it and solve its joint path from the
        joints commanded now; `start` uses that path while the commanded joints stay the same."""
        path = as_path(trajectory)
        q_from = self._q_cmd.copy()
        here = kinematics.fk(q_from)
        if not self.limits.within_start_tolerance((path.position[0], path.orientation[0]), here):
            dist, angle = pose_gap((path.position[0], path.orientation[0]), here)
            tolerance = self.limits.start_tolerance
            raise TrajectoryRefused(f"trajectory starts {dist * 1000:.1f} mm and {np.degrees(angle):.1f} deg from "
                                    f"the current TCP pose (tolerance {tolerance[0] * 1000:g} mm, "
                                    f"{np.degrees(tolerance[1]):.1f} deg); move_to its start first")
        dense = time_path(path, self.limits, CONTROL_DT, q_start=q_from)
        q = check_trajectory(dense, self.limits, q_start=q_from)
        return Prepared(self, path, (q_from, dense, q))

    def start(self, prepared: Prepared) -> Motion:
        self._refuse_if_moving()
        if prepared.robot is not self or prepared.plan is None or not np.array_equal(prepared.plan[0], self._q_cmd):
            prepared = self.prepare(prepared.trajectory)   # not ours, or the arm was commanded since
        _, dense, q = prepared.plan
        return self._tell(self._start(dense, q), dense.position, dense.orientation, dense.t)

    def _refuse_if_moving(self) -> None:
        if self._segment is not None and self._segment.get("stopping"):
            raise RobotError("the arm is braking to a stop: wait until it is at rest (state().moving false)")
        if self._segment is not None:
            raise RobotError("the arm is moving: wait for the motion to finish or stop() it first")

    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        path = plan_move(self.commanded_pose(), (position, orientation), self.limits, speed, acc, CONTROL_DT)
        return self.execute(replace(path, fit=Fit(speed, acc)))

    def stop(self) -> None:
        self._brake(emergency=False)

    def emergency_stop(self) -> None:
        """Brake at the acceleration limits, reached within one control period rather than along the jerk
        limit (the driver's watchdog and a lost lease holder stop the arm so); overrides a stop() under way."""
        self._brake(emergency=True)

    def _brake(self, emergency: bool) -> None:
        seg = self._segment
        if seg is None or (seg.get("stopping") and (seg.get("emergency") or not emergency)):
            return
        path, tau = seg["path"], self.cell.time - seg["t0"]
        i = int(np.clip(np.searchsorted(path.t, tau), 1, len(path.t) - 1))
        dt = path.t[i] - path.t[i - 1]
        v = (path.position[i] - path.position[i - 1]) / dt
        rots = Rotation.from_quat(path.orientation[[i - 1, i]])
        w = (rots[1] * rots[0].inv()).as_rotvec() / dt
        p, o = kinematics.fk(self._q_cmd)
        brake = stop_path(p, o, v, w, self.limits, CONTROL_DT, ramp_s=CONTROL_DT if emergency else None)
        q = np.empty((len(brake.t), 6))
        q_prev = self._q_cmd
        for k in range(len(brake.t)):
            try:
                q_prev = kinematics.ik(brake.position[k], brake.orientation[k], q_prev)
            except TrajectoryRefused:
                pass  # hold the last solvable target rather than refuse a stop
            q[k] = q_prev
        seg["motion"].status = "stopped"
        if len(brake.t) < 2:  # at rest already (stop_path gives one sample): hold here, nothing to play
            self._q_cmd, self._segment = q[-1], None
            return
        self._start(brake, q)
        self._segment.update(stopping=True, emergency=emergency)

    def _start(self, path: TcpTrajectory, q: np.ndarray) -> Motion:
        motion = Motion(duration=path.duration)
        self._segment = {"path": path, "q": q, "t0": self.cell.time, "motion": motion}
        return motion

    def gripper(self, position: float) -> Motion:
        try:
            value = float(position)
        except (TypeError, ValueError):
            raise RobotError(f"gripper position must be a number {gripper.RANGE}, got {position!r}") from None
        if not gripper.in_range(value):
            raise RobotError(f"gripper position {value} outside {gripper.RANGE}")
        self.cell.data.ctrl[6] = gripper.to_metres(value)
        if self._grip is not None and self._grip.running:
            self._grip.status = "stopped"
        self._grip = Motion()
        self._grip_since = self.cell.time
        return self._grip

    # -- control (called by the cell every period) --------------------------------------------------------
    def control(self, time: float) -> None:
        seg = self._segment
        if seg is not None:
            tau = time + CONTROL_DT - seg["t0"]   # the target for the end of this period
            path, q = seg["path"], seg["q"]
            k = np.searchsorted(path.t, tau)
            if k >= len(path.t):
                self._q_cmd = q[-1]
                qd = qdd = np.zeros(6)
                motion = seg["motion"]
                if motion.running:
                    motion.status, motion.progress = "done", 1.0
                self._segment = None
            else:
                k, qdd = max(k, 1), np.zeros(6)
                frac = (tau - path.t[k - 1]) / (path.t[k] - path.t[k - 1])
                self._q_cmd = q[k - 1] + frac * (q[k] - q[k - 1])
                qd = (q[k] - q[k - 1]) / (path.t[k] - path.t[k - 1])
                if k >= 2:
                    qdd = (qd - (q[k - 1] - q[k - 2]) / (path.t[k - 1] - path.t[k - 2])) / (path.t[k] - path.t[k - 1])
                if seg["motion"].running:
                    seg["motion"].progress = float(tau / max(path.duration, 1e-9))
                    if path.gripper is not None:
                        self.cell.data.ctrl[6] = gripper.to_metres(np.interp(tau, path.t, path.gripper))
                seg["motion"].history.append((time, *self.cell.data.site("tcp").xpos))
            self.cell.data.ctrl[:6] = self._q_cmd + self._kv_over_kp * qd + self._inertial(qdd) / self._kp
        self._update_gripper(time)

    def _inertial(self, qdd: np.ndarray) -> np.ndarray:
        """The joint torques the arm's inertia needs for the joint accelerations `qdd` (M qdd, arm rows)."""
        m, d = self.cell.model, self.cell.data
        full = np.zeros(m.nv)
        full[self._dof] = qdd
        out = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, out, full)
        return out[self._dof]

    def _gripper_units(self) -> float:
        return float(gripper.from_metres(self.cell.data.ten_length[self._tendon]))

    def _update_gripper(self, time: float) -> None:
        grip = self._grip
        if grip is None or not grip.running or time - self._grip_since < 0.1:
            return
        target = gripper.from_metres(self.cell.data.ctrl[6])
        speed = abs(self.cell.data.qvel[6]) + abs(self.cell.data.qvel[7])
        if abs(self._gripper_units() - target) < 20 or speed < 1e-3:   # reached, or blocked by an object
            grip.status, grip.progress = "done", 1.0
            grip.duration = time - self._grip_since
