"""The robot nodes against the MuJoCo cell: a halted Skill stops the arm, gripper/IsHolding semantics,
clear failures without a camera, and the Skill's motion shaping."""

import threading
from pathlib import Path

import numpy as np
import pytest
from py_trees.common import Status
from scipy.spatial.transform import Rotation

from bt_runtime.core.backend import Backend, make_backend
from bt_runtime.core.clock import PacedClock
from bt_runtime.core.context import Context
from bt_runtime.tree.loader import build_tree, load_tree
from bt_runtime.tree.treefile import read_tree
from drivers.robot import Limits
from skills import DMP, load_demos
from skills.nodes import Request, generate, gripper_event, limit_tilt, through


@pytest.fixture
def tree_of(tmp_path):
    def build(yaml_root: str, backend: Backend):
        path = tmp_path / "tree.yaml"
        path.write_text(f"version: 1\nroot:\n  {yaml_root}\n")
        return load_tree(path, {}, Context(backend.clock, backend.services, 0))
    return build


@pytest.fixture
def sim():
    backend = make_backend("sim", {"seed": 0})
    yield backend
    backend.close()


def tick(tree, backend, n=1):
    """Tick up to n times, stopping when the root has finished."""
    for _ in range(n):
        tree.tick()
        if tree.root.status != Status.RUNNING:
            return
        backend.clock.wait(0.02)


@pytest.mark.slow
def test_a_halted_skill_stops_the_arm_within_the_deceleration_time(sim, tree_of):
    robot = sim.services["robot"]
    tree = tree_of("Skill: {skill: place, goal: {position: [0.47, 0.25, 0.10]}}", sim)
    tick(tree, sim, 60)   # 1.2 s into the motion
    assert tree.root.status == Status.RUNNING and robot.state().moving
    p0 = robot.state().position
    tick(tree, sim, 1)
    assert np.linalg.norm(robot.state().position - p0) > 1e-4  # it is really moving
    tree.root.stop(Status.INVALID)
    v, a = robot.limits.max_tcp_speed, robot.limits.max_tcp_acc
    sim.clock.wait(v / a + 0.3)  # from full speed at full deceleration, plus the jerk ramps
    assert not robot.state().moving
    p1 = robot.state().position
    sim.clock.wait(0.2)
    assert np.linalg.norm(robot.state().position - p1) < 1e-3


def test_in_real_time_a_skill_plans_off_the_tick_thread_and_a_halt_while_planning_moves_nothing(sim, tree_of):
    robot, paced = sim.services["robot"], PacedClock(sim.clock)
    realtime = Backend(paced, sim.services)
    skill = "Skill: {skill: place, goal: {position: [0.47, 0.25, 0.10]}}"
    tree = tree_of(skill, realtime)
    tree.tick()
    assert tree.root.status == Status.RUNNING and tree.root.feedback_message == "planning"
    tree.root.stop(Status.INVALID)                      # halted before its plan is there
    before = robot.state().position
    paced.wait(0.5)                                     # long past the plan's end: nothing may start
    assert not robot.state().moving and np.linalg.norm(robot.state().position - before) < 1e-4
    tree = tree_of(skill, realtime)
    for _ in range(100):
        tree.tick()
        if robot.state().moving:
            break
        paced.wait(0.02)
    assert robot.state().moving and tree.root.feedback_message.startswith("place: ")   # planned, then started
    tree.root.stop(Status.INVALID)


def test_in_real_time_a_move_is_checked_off_the_tick_thread_and_started_on_it(sim, tree_of, monkeypatch):
    from drivers import kinematics
    solved_in, ik_path = [], kinematics.ik_path
    monkeypatch.setattr(kinematics, "ik_path", lambda *a, **k: solved_in.append(threading.current_thread()) or ik_path(*a, **k))
    robot, paced = sim.services["robot"], PacedClock(sim.clock)
    p, o = robot.commanded_pose()
    tree = tree_of(f"MoveTo: {{pose: {{position: {(p + [0.0, 0.1, 0.0]).tolist()}, orientation: {o.tolist()}}}}}",
                   Backend(paced, sim.services))
    tree.tick()
    assert tree.root.feedback_message == "planning" and not robot.state().moving
    for _ in range(100):
        paced.wait(0.02)
        tree.tick()
        if robot.state().moving:
            break
    assert robot.state().moving and tree.root.feedback_message.startswith("move: ")
    assert solved_in and threading.main_thread() not in solved_in   # every IK check ran in the planner
    tree.root.stop(Status.INVALID)


def test_in_real_time_a_skill_looks_its_model_up_off_the_tick_thread(sim, tree_of, monkeypatch):
    library, paced = sim.services["skills"], PacedClock(sim.clock)
    tree = tree_of("Skill: {skill: place, goal: {position: [0.47, 0.25, 0.10]}}", Backend(paced, sim.services))
    looked_up_in, model = [], library.model   # the model file read, the demonstrations hashed
    monkeypatch.setattr(library, "model", lambda *a: looked_up_in.append(threading.current_thread()) or model(*a))
    for _ in range(100):
        tree.tick()
        if sim.services["robot"].state().moving:
            break
        paced.wait(0.02)
    assert sim.services["robot"].state().moving
    assert looked_up_in and threading.main_thread() not in looked_up_in
    tree.root.stop(Status.INVALID)


def test_a_refused_move_fails_the_node_with_the_refusal(sim, tree_of):
    tree = tree_of("MoveTo: {pose: {position: [1.5, 0.0, 0.2]}}", sim)
    tick(tree, sim)
    assert tree.root.status == Status.FAILURE
    assert "workspace" in tree.root.feedback_message


def test_is_holding_needs_something_between_the_fingers(sim, tree_of):
    empty = tree_of("Sequence: {children: [GripperClose: {object: red_cube}, IsHolding: {}]}", sim)
    tick(empty, sim, 150)
    assert empty.root.status == Status.FAILURE   # closed to the cube's closing on nothing
    opened = tree_of("Sequence: {children: [GripperOpen, IsHolding: {}]}", sim)
    tick(opened, sim, 150)
    assert opened.root.status == Status.FAILURE


def test_locate_fails_clearly_without_a_camera(tree_of):
    backend = Backend()
    tree = tree_of("LocateObject: {object: red_cube, out: '{p}'}", backend)
    tick(tree, backend)
    assert tree.root.status == Status.FAILURE
    assert "service 'vision' (a camera: " in tree.root.feedback_message and "BT_RUNTIME_CAMERA" in tree.root.feedback_message


def test_locate_finds_the_cube_where_the_simulator_has_it(sim, tree_of):
    tree = tree_of("Sequence: {children: [MoveTo: {pose: {position: [0.36, -0.22, 0.40], orientation: "
                   "[0.7071, -0.7071, 0.0, 0.0]}}, LocateObject: {object: red_cube, out: '{p}'}]}", sim)
    tick(tree, sim, 200)
    assert tree.root.status == Status.SUCCESS
    found = np.array(tree.blackboard.get("/p")["position"])
    truth = sim.services["sim"].object_pose("red_cube")[0]
    assert np.linalg.norm(found - truth) < 0.01


def test_in_real_time_vision_detects_off_the_tick_thread_and_still_locates_the_cube(sim, tree_of, monkeypatch):
    from perception import service
    detected_in, detect = [], service.detect_markers
    monkeypatch.setattr(service, "detect_markers",
                        lambda *a, **k: detected_in.append(threading.current_thread()) or detect(*a, **k))
    paced = PacedClock(sim.clock)
    tree = tree_of("Sequence: {children: [MoveTo: {pose: {position: [0.36, -0.22, 0.40], orientation: "
                   "[0.7071, -0.7071, 0.0, 0.0]}}, LocateObject: {object: red_cube, out: '{p}'}]}",
                   Backend(paced, sim.services))
    for _ in range(400):
        tree.tick()
        if tree.root.status != Status.RUNNING:
            break
        paced.wait(0.02)
    assert tree.root.status == Status.SUCCESS, tree.root.tip().feedback_message
    assert detected_in and threading.main_thread() not in detected_in
    truth = sim.services["sim"].object_pose("red_cube")[0]
    assert np.linalg.norm(np.array(tree.blackboard.get("/p")["position"]) - truth) < 0.01


def test_gripper_event_and_via_point():
    g = np.concatenate([np.full(50, 850.0), np.linspace(850, 350, 20), np.full(30, 350.0)])
    k, closes = gripper_event(g)
    assert closes and 55 <= k <= 65
    t = 0.01 * np.arange(100)
    p = np.column_stack([t, np.zeros(100), 0.2 - t * 0.1])
    r = Rotation.from_euler("z", np.linspace(0, 0.2, 100)[:, None])
    target = p[k] + [0.01, -0.02, 0.005]
    p2, r2 = through(t, p, r, k, target, Rotation.from_euler("z", 0.5))
    assert np.allclose(p2[k], target) and np.allclose(p2[0], p[0])
    assert (r2[k] * Rotation.from_euler("z", 0.5).inv()).magnitude() < 1e-9


def test_limit_tilt_caps_the_rotation_and_stays_continuous():
    n = 400
    s = np.clip((np.arange(n) - 100) / 100, 0, 1) * np.clip((350 - np.arange(n)) / 100, 0, 1)
    angles = np.radians(110) * np.minimum(s * 1.5, 1.0)
    r = Rotation.from_rotvec(np.outer(angles, [0, 0, 1.0]))
    p = np.column_stack([0.3 + 0.05 * np.sin(angles), np.zeros(n), 0.2 + 0.02 * angles])
    p2, r2 = limit_tilt(p, r, np.radians(60), hold=1.0)
    tilt = (r2 * r2[0].inv()).magnitude()
    assert np.degrees(tilt.max()) == pytest.approx(60, abs=0.5)
    assert np.max(np.linalg.norm(np.diff(p2, axis=0), axis=1)) < 0.002   # no jumps
    assert np.allclose(p2[-1], p[-1])
    held = np.sum(np.abs(tilt - tilt.max()) < 1e-6)
    assert held >= 100   # the 1 s hold at 100 samples/s


def test_limit_tilt_joins_the_motion_at_its_own_pace():
    """Where the capped tipping leaves and rejoins the generated motion (tilt under 3 deg, the arm still
    moving) the pace matches: eased to rest there, the speed jumped at the joins, and fitting the pour
    into the acceleration limits slowed all of it 2 to 3.4 times (GMM-GMR's 9.6 s pour took 34 s)."""
    dt, n = 0.01, 700
    t = dt * np.arange(n)
    ramp = np.clip((t - 1.0) / 2.0, 0, 1) - np.clip((t - 4.0) / 2.0, 0, 1)
    angles = np.radians(110) * (10 * ramp**3 - 15 * ramp**4 + 6 * ramp**5)   # tip 2 s, 1 s at 110 deg, back 2 s
    r = Rotation.from_rotvec(np.outer(angles, [1.0, 0, 0]))
    # moving before and after the tipping, slowing down into it and speeding up out of it, as a pour does
    pace = 0.5 * (1 + np.cos(np.pi * np.clip(t - 1.0, 0, 1))) + 0.5 * (1 - np.cos(np.pi * np.clip(t - 5.0, 0, 1)))
    p = np.column_stack([0.3 + 0.05 * np.cumsum(pace) * dt, np.zeros(n), 0.2 - 0.05 * np.sin(angles)])

    def peak_acc(position, rotations):
        linear = np.linalg.norm(np.diff(position, 2, axis=0), axis=1) / dt**2
        turning = (rotations[1:] * rotations[:-1].inv()).as_rotvec() / dt
        return linear.max(), np.linalg.norm(np.diff(turning, axis=0), axis=1).max() / dt

    p2, r2 = limit_tilt(p, r, np.radians(60), hold=1.0)
    assert np.degrees((r2 * r2[0].inv()).magnitude().max()) == pytest.approx(60, abs=0.5)
    linear, angular = peak_acc(p, r)
    linear2, angular2 = peak_acc(p2, r2)
    assert linear2 < 1.2 * linear and angular2 < 1.2 * angular, (linear, linear2, angular, angular2)


def test_a_relative_start_moves_the_demonstrated_pour_to_the_glass():
    """With `relative_start` the pour starts at its end less the demos' mean span, wherever the glass is, so
    the learned motion is the one shown, moved (tipped at the same place over the glass), not stretched
    over the span from a fixed start (BC then tipped up to 43 mm off where the drops land in the glass)."""
    model = DMP().fit(load_demos(Path(__file__).resolve().parents[2] / "data" / "demos" / "pour"))
    held = Rotation.from_euler("x", 90, degrees=True).as_quat()      # the bottle held from the side
    here = (np.array([0.30, 0.08, 0.22]), held)

    class Robot:
        limits = Limits()

    span = model.default_goal.position - model.default_start.position
    shapes = []
    for glass in ([0.43, 0.07, 0.06], [0.52, 0.12, 0.06]):
        end = (np.array(glass) + [-0.025, -0.003, 0.15], held)
        request = Request(Robot(), model, here, end, model.mean_duration, "end", np.radians(80), 1.0, None,
                          "pour", relative_start=True)
        path = generate(request)[0][0]
        assert np.allclose(path.position[0], end[0] - span) and np.allclose(path.position[-1], end[0])
        assert np.allclose(path.orientation[0], held) or np.allclose(path.orientation[0], -held)
        shapes.append(path.position - path.position[-1])
    assert len(shapes[0]) == len(shapes[1]) and np.abs(shapes[0] - shapes[1]).max() < 1e-6
    # start_min keeps the start clear of what stands nearer the robot (the bottle put aside): the motion
    # starts where it first is within the bound, from rest, and the rest of it is the motion generated
    # (raising the start to the bound squeezed the pour towards the glass: 3.3 cm too far on, level 2)
    free = generate(Request(Robot(), model, here, end, model.mean_duration, "end", None, 0.0, None, "pour",
                            relative_start=True))[0][0]
    bounded = generate(Request(Robot(), model, here, end, model.mean_duration, "end", None, 0.0, None, "pour",
                               relative_start=True, start_min=np.array([0.40, -np.inf, -np.inf])))[0][0]
    assert free.position[0][0] < 0.40 <= bounded.position[0][0] < 0.405
    assert np.linalg.norm(bounded.position[1] - bounded.position[0]) < 1e-4           # from rest
    off_path = [np.linalg.norm(free.position - p, axis=1).min() for p in bounded.position]
    assert max(off_path) < 1e-3 and np.allclose(bounded.position[-1], end[0])
    assert len(bounded.position) < len(free.position)


@pytest.mark.parametrize("value", [[0.4, None], "0.4", [0.4, "x", None], None])
def test_a_malformed_start_min_fails_the_node_naming_it(value):
    from bt_runtime.nodes.base import NodeFailure
    from skills.nodes import _bounds

    with pytest.raises(NodeFailure, match=r"start_min: expected \[x, y, z\] \(numbers or null\), got"):
        _bounds(value)
    assert _bounds([0.28, None, None]).tolist() == [0.28, -np.inf, -np.inf]


@pytest.mark.slow
def test_pick_looks_from_the_table_view_for_an_object_out_of_its_own_view(sim, tmp_path):
    """A cube that missed the basket lies beside it, out of the cube view (level 1, seed 3002): the retried
    pick looked for it there three times and gave up; it now looks from the table view too."""
    from drivers.sim import scene

    cell = sim.services["sim"]
    scene.set_pose(cell.model, cell.data, "red_cube", np.array([0.574, 0.162, 0.02]), Rotation.from_euler("z", 0.3))
    trees = Path(__file__).resolve().parents[2] / "trees"
    path = tmp_path / "pick.yaml"
    path.write_text(f"version: 1\ninclude: ['{trees / 'common.yaml'}']\nroot:\n  SubTree: {{ref: PICK, object: red_cube}}\n")
    tree = build_tree(read_tree(path, include_dirs=[trees]), {}, Context(sim.clock, sim.services, 0))
    tick(tree, sim, 2000)
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
    assert cell.data.body("red_cube").xpos[2] > 0.1   # held, lifted


@pytest.mark.slow
def test_a_cube_upside_down_in_the_basket_is_checked_from_the_side(sim, tmp_path):
    """Its bottom has no tag: the look from above sees none (the BC pick flipped a cube, thesis preset, seed
    3006); CHECK_PLACED then looks from the table view and finds it in the basket."""
    from drivers.sim import scene

    cell = sim.services["sim"]
    basket = cell.data.body("basket").xpos.copy()
    spot = basket + [0.03, 0.03, 0.0]
    scene.set_pose(cell.model, cell.data, "red_cube", spot + [0.0, 0.0, 0.025], Rotation.from_euler("x", np.pi))
    trees = Path(__file__).resolve().parents[2] / "trees"
    path = tmp_path / "check.yaml"
    path.write_text(f"version: 1\ninclude: ['{trees / 'common.yaml'}', '{trees / 'checks.yaml'}']\nroot:\n"
                    f"  SubTree: {{ref: CHECK_PLACED, object: red_cube, target: basket, "
                    f"at: {{position: [{spot[0]}, {spot[1]}, 0.04]}}}}\n")
    tree = build_tree(read_tree(path, include_dirs=[trees]), {}, Context(sim.clock, sim.services, 0))
    tick(tree, sim, 1500)
    assert tree.root.status == Status.SUCCESS, tree.root.feedback_message
