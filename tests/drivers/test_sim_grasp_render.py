"""The glass stays in the gripper through a shake, and the wrist camera's frames still show the tags."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from drivers import Limits, kinematics  # noqa: E402
from drivers.execution import TcpTrajectory  # noqa: E402
from drivers.sim import (  # noqa: E402
    SimCell,
    SimRobot,
    scene,  # noqa: E402
)
from drivers.sim.teacher import Teacher, run_steps  # noqa: E402
from perception import detect_markers  # noqa: E402

GLASS_CLOSING = 600          # perception/config/glossary.yaml: the gripper position that holds the glass


@pytest.fixture(scope="module")
def cell():
    c = SimCell()
    yield c
    c.close()


def shake_path(robot, freq: float, acc: float, seconds: float) -> TcpTrajectory:
    """A sinusoid along world y (and a little z) about the commanded pose, peak acceleration `acc`."""
    p0, q0 = robot.commanded_pose()
    t = np.arange(0, seconds, 0.01)
    ramp = np.clip(np.minimum(t, seconds - t) / 0.4, 0, 1)
    ramp = 10 * ramp ** 3 - 15 * ramp ** 4 + 6 * ramp ** 5
    axis = np.array([0, 1.0, 0.3]) / np.linalg.norm([0, 1.0, 0.3])
    offset = acc / (2 * np.pi * freq) ** 2 * ramp * np.sin(2 * np.pi * freq * t)
    return TcpTrajectory(t, p0 + offset[:, None] * axis, np.tile(q0, (len(t), 1)))


# Closing fully presses with the gripper's whole force (30 N), which used to push the pads through the
# glass's thin walls; the glass's yaw decides whether the pads meet a wall's face or a corner between two.
@pytest.mark.parametrize("closing, yaw_deg", [(GLASS_CLOSING, 22.5), (0, 0.0), (0, 22.5)])
def test_glass_held_through_a_shake(cell, closing, yaw_deg):
    cell.reset()
    cell._controllers.clear()
    robot = SimRobot(cell, Limits(max_tcp_acc=4.0))      # twice the teacher's shake, to have a margin
    glass = cell.object_pose("glass")[0]
    scene.set_pose(cell.model, cell.data, "glass", glass, Rotation.from_euler("z", yaw_deg, degrees=True))
    cell.put_cap("glass")
    steps = Teacher(cell, np.random.default_rng(0))._grasp_side(robot, "glass", 0.06, 0.12, turn=np.radians(15))
    run_steps(robot, cell, [(kind, closing if kind == "grip" else arg) for kind, arg in steps], None, 0.01)
    assert cell.held() == "glass"

    def glass_in_tcp():
        state = robot.state()
        return Rotation.from_quat(state.orientation).inv().apply(cell.object_pose("glass")[0] - state.position)

    before = glass_in_tcp()
    run_steps(robot, cell, [("move", shake_path(robot, freq=2.5, acc=3.0, seconds=2.0))], None, 0.01)
    cell.step(0.2)
    assert cell.held() == "glass"
    assert np.linalg.norm(glass_in_tcp() - before) < 0.003
    assert cell.is_capped("glass")


def look_down_at(cell, target, height: float = 0.2) -> None:
    """Put the arm (no motion) with the TCP pointing down and the wrist camera `height` + 0.11 m above
    `target`: the camera sits 0.07 m along the TCP's x and 0.11 m behind it."""
    R = Rotation.from_quat([1.0, 0, 0, 0])
    tcp = np.asarray(target) + [0, 0, height] - R.apply([0.07, 0, 0])
    cell.data.qpos[:6] = kinematics.ik(tcp, R.as_quat(), kinematics.HOME)
    mujoco.mj_forward(cell.model, cell.data)


@pytest.mark.parametrize("tag_id", [1, 2, 3, 10, 11])
def test_tags_seen_from_the_wrist_camera(cell, tag_id):
    cell.reset(0)
    poses = [T for i, T in cell.tag_poses() if i == tag_id and T[2, 2] > 0.9]     # the tag facing up
    assert poses, f"tag {tag_id} has no upward face"
    T_base_tag = poses[0]
    look_down_at(cell, T_base_tag[:3, 3])
    rgb, depth = cell.render("wrist_cam")
    markers = [m for m in detect_markers(rgb, cell.camera_matrix(), np.zeros(5), 0.03, depth=depth)
               if m.id == tag_id]
    assert markers, f"tag {tag_id} not detected from the wrist camera"
    T_base_seen = cell.camera_pose() @ markers[0].T_cam_tag
    assert np.linalg.norm(T_base_seen[:3, 3] - T_base_tag[:3, 3]) < 0.004
    assert markers[0].depth_residual < 0.002       # the rendered depth agrees with the tag's pose


def test_depth_matches_the_scene(cell):
    cell.reset(0)
    look_down_at(cell, cell.object_pose("tray")[0], height=0.25)
    _, depth = cell.render("wrist_cam", 320, 240)
    T = cell.camera_pose()
    tray_top = cell.object_pose("tray")[0][2] + 0.01
    centre = depth[120, 160]      # the optical axis ends on the tray
    assert abs(centre - (T[2, 3] - tray_top)) < 0.002
    with pytest.raises(KeyError, match="no camera named 'nope'"):
        cell.render("nope", 320, 240)
