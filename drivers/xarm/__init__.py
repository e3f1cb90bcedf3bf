"""The real xArm6: the driver over xarm-python-sdk (`robot`), its error tables (`errors`), the mode-0
waypoint post-processing (`waypoints`) and an emulated controller for tests and CI (`emulator`)."""

from .robot import XArmRobot, from_sdk_pose, to_sdk_poses

__all__ = ["XArmRobot", "from_sdk_pose", "to_sdk_poses"]
