"""Robot drivers: one interface (`Robot`) for the MuJoCo xArm6 cell and the real arm, checked jerk-limited
execution, and the demonstration recorder. MuJoCo is imported only when the simulation is used."""

import os

# MuJoCo chooses its OpenGL platform when it is first imported (by drivers.sim): without a display,
# render offscreen through EGL (Mesa on the CPU here) unless the user chose a platform
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from .execution import Fit, TcpTrajectory, check_trajectory, plan_move, retime, time_path
from .robot import Limits, Motion, Robot, RobotError, RobotState, TrajectoryLike, TrajectoryRefused

__all__ = ["Limits", "Motion", "TcpTrajectory", "Robot", "RobotError", "RobotState", "SimCell", "SimRobot",
           "TrajectoryLike", "TrajectoryRefused", "Fit", "check_trajectory", "plan_move", "retime", "time_path"]


def __getattr__(name):
    if name in ("SimCell", "SimRobot"):
        from . import sim
        return getattr(sim, name)
    raise AttributeError(f"module 'drivers' has no attribute {name!r}")
