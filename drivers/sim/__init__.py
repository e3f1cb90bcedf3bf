"""The simulated cell in MuJoCo: the cell and its ground truth (`cell`), rendering (`render`), the simulated
arm (`robot`), the liquid (`liquid`), the seeded object layout (`scene`), the randomised cells (`randomize`), the simulated person (`human`)
and the scripted demonstrator (`teacher`)."""

from .cell import CAPS, CONTROL_DT, GRIPPER_OPEN_M, HANDED_OVER, OBJECTS, SimCell, load_model
from .robot import SimRobot

__all__ = ["CAPS", "CONTROL_DT", "GRIPPER_OPEN_M", "HANDED_OVER", "OBJECTS", "SimCell", "SimRobot", "load_model"]
