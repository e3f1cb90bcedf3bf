"""drivers/scene_check.py and drivers/known_scene.py: a motion is checked against the objects vision located
before anything moves, by the rules of intended contact, and a blocked MoveTo goes round."""

from pathlib import Path

import numpy as np
import pytest
from py_trees.common import Status

from bt_runtime.core.backend import make_backend
from bt_runtime.core.context import Context
from bt_runtime.tree.loader import load_tree
from drivers import Limits, TrajectoryRefused, kinematics, scene_check
from drivers.execution import TcpTrajectory, check_trajectory, plan_move, retime
from drivers.scene_check import Obstacle, Scene, SceneCollision
from perception.glossary import load_glossary
from perception.objects import TrackedObject

DOWN = np.array([1.0, 0.0, 0.0, 0.0])   # the tool pointing down (HOME's orientation)
LIMITS = Limits()


class Located:
    """A vision service's public queries (objects, glossary, now) answering with objects placed by the test:
    what the camera would have located, so that each test puts an object where it wants it."""

    def __init__(self, **positions):
        self.glossary, self.positions = load_glossary(), positions

    def now(self) -> float:
        return 100.0

    def objects(self, max_age=None):
        return [TrackedObject(name, self.glossary.get(name).tag_id, np.asarray(p, float), 0.0, 99.0, 1.0,
                              np.asarray(p, float)) for name, p in self.positions.items()]


def cylinder(name, centre, width=0.06, height=0.2):
    return Obstacle(name, "cylinder", width, height, np.asarray(centre, float), np.array([0, 0, 0, 1.0]))


def checked(start, goal, scene, q_start=kinematics.HOME):
    """A straight move checked from `q_start` against `scene` as the drivers check it."""
    path = retime(plan_move(start, goal, LIMITS), LIMITS)
    return check_trajectory(TcpTrajectory(path.t, path.position, path.orientation, scene=scene), LIMITS, q_start)


HOME_POSE = kinematics.fk(kinematics.HOME)


def test_a_move_through_a_located_bottle_is_refused_naming_it_and_where():
    goal = (np.array([0.369, 0.25, 0.15]), DOWN)
    with pytest.raises(SceneCollision) as refusal:
        checked(HOME_POSE, goal, Scene((cylinder("bottle_a", [0.37, 0.12, 0.1]),)))
    message = str(refusal.value)
    assert refusal.value.obstacle == "bottle_a" and "would touch bottle_a at [" in message and "mm in the base frame" in message
    assert "(t = " in message and refusal.value.part.split("/")[0] in ("left_finger", "right_finger", "link6")
    x, y, z = refusal.value.point
    assert np.hypot(x - 0.37, y - 0.12) < 0.035 + 0.006 and z <= 0.2 + 0.006   # on the bottle's surface
    checked(HOME_POSE, goal, Scene((cylinder("bottle_a", [0.37, -0.2, 0.1]),)))   # moved away: clear


def test_a_thin_object_between_two_samples_is_not_jumped():
    """A 4 mm rod across a fast move: the windows' bounds, not the samples' spacing, decide."""
    rod = Obstacle("tray", "box", 0.004, 0.4, np.array([0.369, 0.12, 0.1]), np.array([0, 0, 0, 1.0]))
    with pytest.raises(SceneCollision, match="tray"):
        checked(HOME_POSE, (np.array([0.369, 0.25, 0.15]), DOWN), Scene((rod,)))


def test_the_first_contact_is_the_one_every_sample_finds():
    """The windowed search returns the sample colliding each sample on its own finds first."""
    scene = Scene((cylinder("bottle_a", [0.37, 0.12, 0.1]), cylinder("glass", [0.45, 0.0, 0.05], 0.07, 0.1)))
    path = retime(plan_move(HOME_POSE, (np.array([0.369, 0.25, 0.15]), DOWN), LIMITS), LIMITS)
    q = kinematics.ik_path(path.position, path.orientation, kinematics.HOME)
    with pytest.raises(SceneCollision) as whole:
        check_trajectory(TcpTrajectory(path.t, path.position, path.orientation, scene=scene), LIMITS, kinematics.HOME)
    first = None
    for i in range(len(q)):
        try:
            check_trajectory(TcpTrajectory(path.t[i:i + 2], path.position[i:i + 2], path.orientation[i:i + 2],
                                           scene=scene), LIMITS, q[i], at_rest=False)
        except SceneCollision as exc:
            first = i + int(str(exc).split()[1])
            break
    assert first is not None and whole.value.time == pytest.approx(path.t[first])


def test_the_fingers_may_touch_what_they_grasp_near_the_grasp_only():
    cube = Obstacle("red_cube", "box", 0.04, 0.04, np.array([0.369, 0.0, 0.02]), np.array([0, 0, 0, 1.0]))
    above = (np.array([0.369, 0.0, 0.12]), DOWN)
    q_above = kinematics.ik(*above, kinematics.HOME)
    checked(above, (cube.position, DOWN), Scene((cube,)), q_above)      # down onto the grasp: intended
    beside = (np.array([0.369, -0.12, 0.03]), DOWN)
    with pytest.raises(SceneCollision, match="would touch red_cube"):    # swept through it on the way: a collision
        checked(beside, (np.array([0.369, 0.12, 0.03]), DOWN), Scene((cube,)), kinematics.ik(*beside, kinematics.HOME))


def test_the_held_object_moves_with_the_gripper_touches_its_table_only_at_the_ends_and_is_checked():
    """A bottle held from above (its centre 0.1 m below the TCP) lifted off the table and carried: it may
    leave the table; carried into the glass it is refused as the held object."""
    held = Obstacle("bottle_a", "cylinder", 0.06, 0.2, np.array([0.0, 0.0, 0.1]), np.array([0, 0, 0, 1.0]))
    start = (np.array([0.40, -0.1, 0.201]), DOWN)
    q0 = kinematics.ik(*start, kinematics.HOME)
    glass = cylinder("glass", [0.40, 0.15, 0.05], 0.07, 0.1)
    checked(start, (np.array([0.40, -0.1, 0.35]), DOWN), Scene((glass,), held), q0)   # lifted off the table
    with pytest.raises(SceneCollision) as refusal:                                    # dragged along it
        checked(start, (np.array([0.40, 0.05, 0.201]), DOWN), Scene((), held), q0)
    assert refusal.value.obstacle == "table" and refusal.value.part == "bottle_a (held)"
    with pytest.raises(SceneCollision, match=r"bottle_a \(held\) would touch glass"):
        checked(start, (np.array([0.40, 0.35, 0.22]), DOWN), Scene((glass,), held), q0)


def test_a_self_collision_is_still_refused_as_one_with_a_scene():
    q = np.linspace(kinematics.HOME, kinematics.HOME + [0, 0, -1.45, 0, 1.8, 0], 200)   # the gripper into the forearm
    p = np.array([kinematics.fk(row)[0] for row in q])
    with pytest.raises(TrajectoryRefused, match="self-collision") as refusal:
        scene_check.check(q, 850, 0.01 * np.arange(len(q)), p, Scene((cylinder("glass", [0.6, 0.3, 0.05], 0.07, 0.1),)))
    assert not isinstance(refusal.value, SceneCollision)


# -- through the nodes, on the simulated arm --------------------------------------------------------------
@pytest.fixture
def sim():
    backend = make_backend("sim", {"seed": 0})
    yield backend
    backend.close()


def run(backend, yaml_root: str, tmp_path: Path, ticks: int = 800):
    path = tmp_path / "tree.yaml"
    path.write_text(f"version: 1\nroot:\n  {yaml_root}\n")
    tree = load_tree(path, {}, Context(backend.clock, backend.services, 0))
    for _ in range(ticks):
        tree.tick()
        if tree.root.status != Status.RUNNING:
            break
        backend.clock.wait(0.02)
    return tree


def pick_tree(cube) -> str:
    return f"Skill: {{skill: pick, goal: {{position: {cube.tolist()}, orientation: {DOWN.tolist()}}}, object: red_cube}}"


@pytest.mark.slow
def test_a_learned_pick_into_a_located_bottle_is_refused_before_anything_moves_and_runs_with_it_away(sim, tmp_path):
    """The bottle stands beside the cube, where the open fingers come down: no via point passes over it
    (the motion must end at the grasp), so the pick fails naming it, and nothing moved."""
    robot = sim.services["robot"]
    cube = sim.services["sim"].object_pose("red_cube")[0]
    sim.services["vision"] = Located(bottle_a=[cube[0], cube[1] - 0.075, 0.1], red_cube=cube)
    joints = robot.state().joints
    tree = run(sim, pick_tree(cube), tmp_path)
    assert tree.root.status == Status.FAILURE
    assert "would touch bottle_a at [" in tree.root.feedback_message, tree.root.feedback_message
    assert np.abs(robot.state().joints - joints).max() < 1e-3 and not robot.state().moving

    sim.services["vision"] = Located(bottle_a=[0.29, 0.30, 0.1], red_cube=cube)   # moved away
    tree = run(sim, pick_tree(cube), tmp_path)
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
    assert sim.services["sim"].held() == "red_cube"


@pytest.mark.slow
def test_a_learned_pick_through_a_located_bottle_is_bent_over_it(sim, tmp_path):
    """Started 0.3 m from the cube, the learned way down passes where the test stands a bottle (it would
    sweep through it): bent through via points, it passes over the bottle and still closes on the cube."""
    from skills.library import SkillLibrary
    from skills.nodes import Request, generate

    robot = sim.services["robot"]
    cube = sim.services["sim"].object_pose("red_cube")[0]
    start = np.array([0.52, 0.05, 0.22])
    model = SkillLibrary(demos_dir=Path(__file__).resolve().parents[2] / "data" / "demos").model("pick", "dmp")
    parts, _ = generate(Request(robot, model, (start, DOWN), (cube, DOWN),
                                model.mean_duration, "event", None, 0.0, "red_cube", "pick"))
    way = parts[0].position
    apart = np.minimum(np.hypot(*(way[:, :2] - start[:2]).T), np.hypot(*(way[:, :2] - cube[:2]).T))
    swept = way[np.argmax(np.where(way[:, 2] < 0.19, apart, -1))]   # under the bottle's top, far from both ends
    assert swept[2] < 0.19 and min(np.hypot(*(swept[:2] - start[:2])), np.hypot(*(swept[:2] - cube[:2]))) > 0.12
    sim.services["vision"] = Located(bottle_a=[swept[0], swept[1], 0.1], red_cube=cube)
    planned = []
    robot.add_trajectory_listener(planned.append)
    tree = run(sim, pick_tree(cube)[:-1] + f", start: {{position: {start.tolist()}, orientation: {DOWN.tolist()}}}}}",
               tmp_path)
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
    assert sim.services["sim"].held() == "red_cube"
    way_down = planned[1]   # after the move to the start
    by_bottle = np.hypot(*(way_down.position[:, :2] - swept[:2]).T) < 0.03
    # the fingertips over its body (170 mm; its 32 mm neck and cap may pass between the open fingers)
    assert by_bottle.any() and way_down.position[by_bottle, 2].min() > 0.17 + 0.013


def test_a_move_to_through_a_located_bottle_goes_over_it_or_is_refused(sim, tmp_path):
    robot = sim.services["robot"]
    planned = []
    robot.add_trajectory_listener(planned.append)
    start = robot.commanded_pose()[0]
    sim.services["vision"] = Located(bottle_a=[0.369, 0.12, 0.1])
    tree = run(sim, f"MoveTo: {{pose: {{position: [0.369, 0.25, 0.15], orientation: {DOWN.tolist()}}}}}", tmp_path)
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
    assert planned[-1].position[:, 2].max() >= max(start[2], 0.15) + 0.05 - 1e-6   # up, over and down
    assert np.linalg.norm(robot.state().position - [0.369, 0.25, 0.15]) < 0.005
    # a goal that puts the gripper's housing into the bottle has no way round
    sim.services["vision"] = Located(bottle_a=[0.369, 0.0, 0.1])
    tree = run(sim, f"MoveTo: {{pose: {{position: [0.369, 0.0, 0.08], orientation: {DOWN.tolist()}}}}}", tmp_path)
    assert tree.root.status == Status.FAILURE and "would touch bottle_a" in tree.root.feedback_message


def test_a_located_bottle_stands_on_the_table_as_its_body_and_its_narrower_top():
    """Seen at its tag's height (90 mm, 10 mm under its middle), a bottle is modelled standing on the table:
    a 60 mm body to 170 mm and its 32 mm neck and cap to 200 mm; a cube seen on another is left up there."""
    from drivers.known_scene import KnownScene

    known = KnownScene(None, Located(bottle_a=[0.3, 0.1, 0.09], red_cube=[0.4, 0.0, 0.062]))
    shapes = {o.name: o for o in known.obstacles()}
    body, top = shapes["bottle_a"], shapes["bottle_a top"]
    assert (body.width, body.position[2] - body.height / 2, body.position[2] + body.height / 2) == \
        pytest.approx((0.06, 0.0, 0.17))
    assert (top.width, top.position[2] - top.height / 2, top.position[2] + top.height / 2) == \
        pytest.approx((0.032, 0.17, 0.2))
    assert shapes["red_cube"].position[2] == pytest.approx(0.062)
    # the fingers leaving the bottle by its neck: 12 mm clear of the top, 3 mm inside the 60 mm cylinder's reach
    beside_neck = np.array([[0.3 + 0.016 + 0.012, 0.1, 0.19]])
    assert not top.inside(beside_neck, 0.003).any() and cylinder("whole", [0.3, 0.1, 0.1]).inside(beside_neck, 0.003).any()
