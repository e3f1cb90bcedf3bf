"""The simulated person takes an object out of the gripper (the `take:` action of the HRC trees)."""

import numpy as np
import pytest

from drivers.sim import HANDED_OVER, SimCell, SimRobot
from drivers.sim.teacher import Teacher, run_steps


@pytest.fixture(scope="module")
def cell():
    c = SimCell()
    yield c
    c.close()


def test_take_refuses_what_the_gripper_does_not_hold(cell):
    cell.reset()
    with pytest.raises(ValueError, match="does not hold glass"):
        cell.take("glass")


@pytest.mark.slow
def test_the_person_takes_the_held_glass_with_its_lid(cell):
    cell.reset()
    cell._controllers.clear()
    robot = SimRobot(cell)
    steps = Teacher(cell, np.random.default_rng(0))._grasp_side(robot, "glass", 0.06, 0.12, turn=np.radians(15))
    run_steps(robot, cell, [(kind, 600 if kind == "grip" else arg) for kind, arg in steps], None, 0.01)
    assert cell.held() == "glass" and cell.is_capped("glass")
    robot.gripper(850)
    cell.take("glass")
    cell.step(1.0)
    position, _ = cell.object_pose("glass")
    assert np.allclose(position[:2], HANDED_OVER, atol=0.01) and position[2] > -0.01  # on the table, not the floor
    assert cell.held() is None and cell.is_capped("glass")
