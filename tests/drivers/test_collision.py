"""drivers/collision.py: the self-collision and table check of joint paths finds what folds the arm into itself
or the table, names it, and passes everything the project does (its demonstrations, straight moves between
HOME and the cell's objects)."""

import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.core.poses import side_grasp
from drivers import Limits, TrajectoryRefused, collision, gripper, kinematics
from drivers.execution import plan_move
from skills.demos import read_csv

ROOT = Path(__file__).resolve().parents[2]
HOME = kinematics.HOME
GRIPPER = set(collision.GRIPPER)


@pytest.fixture(scope="module")
def checker():
    return collision.shared()


def towards(delta, samples: int = 200) -> np.ndarray:
    """A straight joint path from HOME to HOME + delta."""
    return np.linspace(HOME, HOME + np.asarray(delta), samples)


def every_sample(checker, q, g=gripper.OPEN):
    """The first contact found by colliding every sample on its own: what skipping must reproduce."""
    g = np.broadcast_to(g, (len(q),))
    for i in range(len(q)):
        contact = checker.first_contact(q[i:i + 1], g[i])
        if contact is not None:
            return i, contact.parts
    return None


def test_the_excluded_pairs_are_the_joints_and_the_gripper(checker):
    """The rule (touching in every sampled configuration, or both parts of the gripper) leaves out the links
    on either side of each joint, the forearm with link 5 (their capsules end at the wrist centre) and the
    gripper's own parts, and nothing else. (A fold at a joint, which its two links cannot show, is found
    through the parts beyond them: FOLDS below.)"""
    assert checker.excluded == (
        ("link_base", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "link4"), ("link3", "link5"),
        ("link4", "link5"), ("link5", "link6"), ("link6", "left_finger"), ("link6", "right_finger"),
        ("left_finger", "right_finger"))
    assert {("link3", "left_finger"), ("link_base", "link4"), ("world", "link4")} <= set(checker.checked)
    assert not set(checker.excluded) & set(checker.checked) and ("world", "link_base") not in checker.checked
    assert len(checker.checked) == 34   # of the 45 pairs of 10 bodies: not the 10 excluded, nor world-base


@pytest.mark.parametrize("opening", [gripper.CLOSED, gripper.OPEN])
def test_home_is_clear(checker, opening):
    assert checker.first_contact(HOME[None], opening) is None


# Joint paths from HOME that fold the arm into itself or put the wrist below the table (found by sampling
# straight joint moves from HOME), each with the bodies that must be named: one of the first set, one of the
# second.
FOLDS = {
    "gripper into the forearm": ([0, 0, -1.45, 0, 1.8, 0], {"link3"}, GRIPPER),
    "gripper into the upper arm": ([0, 0, 0, 0, 1.75, 0], {"link2"}, GRIPPER),
    "gripper into the base": ([0, 0, 0.9, 0, 0, 0], {"link_base"}, GRIPPER),
    "fingers into link 1": ([0, 0, 0.4, 0, 1.15, 0], {"link1"}, {"left_finger", "right_finger"}),
    "forearm folded onto the upper arm": ([0, -0.5, 0.8, 0, 0, 0], {"link1", "link2"}, {"link3", "link4"}),
    "wrist below the table": ([0, 1.35, 0, 0, 1.7, 0], {"world"}, {"link4", "link5"}),
}


@pytest.mark.parametrize("name", FOLDS)
def test_a_fold_is_found_at_the_sample_colliding_every_sample_finds(checker, name):
    delta, one, other = FOLDS[name]
    q = towards(delta)
    assert np.all((q >= kinematics.JOINT_LIMITS[:, 0]) & (q <= kinematics.JOINT_LIMITS[:, 1]))
    contact = checker.first_contact(q)
    assert contact is not None, name
    a, b = contact.bodies
    assert (a in one and b in other) or (b in one and a in other), contact
    assert contact.distance < checker.margin
    assert (contact.sample, contact.parts) == every_sample(checker, q)
    if name == "wrist below the table":   # the TCP itself stays above the workspace box's floor
        assert kinematics.fk(q[contact.sample])[0][2] > Limits().workspace_min[2]
        assert collision.CollisionChecker(table=False).first_contact(q[:contact.sample + 1]) is None


def test_check_names_the_sample_time_parts_and_point(checker):
    q = towards(FOLDS["gripper into the forearm"][0])
    t = 0.01 * np.arange(len(q))
    contact = checker.first_contact(q)
    with pytest.raises(TrajectoryRefused) as refused:
        checker.check(q, t=t)
    message = str(refused.value)
    assert message.startswith(f"sample {contact.sample} (t = {t[contact.sample]:.3f} s): self-collision: ")
    assert " and ".join(contact.parts) in message and ("mm apart" in message or "overlap by" in message)
    assert str(np.round(contact.point, 3).tolist()) in message and "(clearance 5 mm)" in message
    with pytest.raises(TrajectoryRefused, match=r"^sample \d+: the arm reaches the table: table and link4"):
        checker.check(towards(FOLDS["wrist below the table"][0]))
    checker.check(towards(np.zeros(6)))   # clear: nothing raised


def test_the_gripper_opening_moves_the_fingers(checker):
    """Fingers closing vertically, the TCP 50 mm over the table: open ones reach into it, closed ones do not;
    given per sample, the first sample at which it is open is refused."""
    R = side_grasp([1.0, 0.0]) * Rotation.from_euler("z", 90, degrees=True)    # tool y (the fingers) vertical
    q = kinematics.ik([0.4, 0.0, 0.05], R.as_quat(), HOME)[None].repeat(100, axis=0)
    assert checker.first_contact(q, gripper.CLOSED) is None
    opening = np.where(np.arange(100) < 60, gripper.CLOSED, gripper.OPEN)
    contact = checker.first_contact(q, opening)
    assert contact.sample == 60 and "world" in contact.bodies


def test_skipping_samples_finds_what_colliding_every_sample_finds(checker):
    """Random smooth joint paths from HOME, fast and slow, gripper moving: the same first contact (or none)."""
    rng = np.random.default_rng(1)
    lo, hi = kinematics.JOINT_LIMITS.T
    found = 0
    for k in range(24):
        speed = rng.normal(0, 0.004 * (1 + k % 4), (300, 6)).cumsum(axis=0)   # steps up to about 0.05 rad
        q = np.clip(HOME + speed.cumsum(axis=0) / 10, lo, hi)
        g = np.clip(425 + np.cumsum(rng.normal(0, 20, 300)), 0, 850)
        expected = every_sample(checker, q, g)
        contact = checker.first_contact(q, g)
        assert (None if contact is None else (contact.sample, contact.parts)) == expected, k
        found += expected is not None
    assert 6 <= found <= 18   # the paths are a mix of clear ones and ones that hit


def test_a_clear_path_is_cleared_colliding_few_samples(checker, monkeypatch):
    """A smooth 10 s joint path around HOME, all six joints moving: cleared a window of 32 samples at a time,
    so few samples are collided."""
    t = np.arange(0.0, 10.0, 0.01)
    q = HOME + 0.2 * np.sin(np.outer(t, [0.5, 0.7, 0.9, 0.6, 0.4, 0.3]))
    collided = []
    collide = checker._collide
    monkeypatch.setattr(checker, "_collide", lambda *args: (collided.append(1), collide(*args)))
    assert checker.first_contact(q) is None
    assert len(collided) < len(q) / 10


def test_a_pairs_distance_changes_no_faster_than_its_rates(checker):
    """The bound the search rests on, against MuJoCo's own distance query (mj_geomDistance): between random
    configurations a small random step apart, no checked pair's distance changes by more than its rates
    times the step."""
    import mujoco

    model, data = checker.model, mujoco.MjData(checker.model)
    lo, hi = kinematics.JOINT_LIMITS.T
    rng = np.random.default_rng(3)
    pairs = list(zip(model.pair_geom1, model.pair_geom2, strict=True))

    def distances(q, opening):
        data.qpos[:] = checker._qpos(q[None], opening)[0]
        mujoco.mj_kinematics(model, data)
        return np.array([mujoco.mj_geomDistance(model, data, g1, g2, 10.0, None) for g1, g2 in pairs])

    worst = 0.0
    for _ in range(100):
        q0, g0 = rng.uniform(lo, hi), rng.uniform(0, 850)
        q1, g1 = q0 + rng.normal(0, 0.02, 6), np.clip(g0 + rng.normal(0, 50), 0, 850)
        d0, d1 = distances(q0, g0), distances(q1, g1)
        bound = checker._rates @ np.abs(np.diff(checker._qpos(np.stack([q0, q1]), np.array([g0, g1])), axis=0))[0]
        apart = (d0 > 0) & (d1 > 0)            # penetration depths are estimates; distances are exact
        assert np.all(np.abs(d1 - d0)[apart] <= bound[apart] + 1e-9)
        worst = max(worst, (np.abs(d1 - d0)[apart] / bound[apart]).max())
    assert worst > 0.3   # the bound is not vacuous: some pair moves at a third of it or more


def solve(position, orientation, q_start=HOME) -> np.ndarray:
    """The joint path ik_path gives from `q_start`, warm-started at ik's solution of the first pose (which is
    ik_path's first sample): the same path, within 0.1 mrad on the demonstrations, without ik_path falling
    back to solving sample after sample from a distant start (0.2 s for all of them instead of 8)."""
    return kinematics.ik_path(position, orientation, kinematics.ik(position[0], orientation[0], q_start))


def demo_paths():
    """(file name, joint path from HOME, gripper openings) of each demonstration in data/demos."""
    for path in sorted((ROOT / "data" / "demos").glob("*/*.csv")):
        demo = read_csv(path)
        yield path.name, solve(demo.y[:, :3], demo.y[:, 3:7]), demo.y[:, 7]


def test_every_demonstration_is_clear(checker):
    """Each demonstration in data/demos, solved from HOME, gripper as demonstrated."""
    names = []
    for name, q, opening in demo_paths():
        assert checker.first_contact(q, opening) is None, name
        names.append(name)
    assert len(names) >= 50


def cell_poses():
    """TCP poses at the cell's objects as the trees take them (scene.xml's default layout): the cubes from
    above at their middle, a cube let go 6 cm over the basket's floor or 2 cm over the tray, the bottles and
    the glass from the side at their grasp heights, the handover pose."""
    world = ET.parse(ROOT / "drivers" / "sim" / "assets" / "scene.xml").getroot().find("worldbody")
    at = {e.get("name"): np.array(e.get("pos").split(), dtype=float) for e in world if e.get("pos")}
    down = np.array([1.0, 0, 0, 0])
    side = side_grasp([np.cos(np.radians(105)), np.sin(np.radians(105))]).as_quat()
    human = world.find("site[@name='human']").get("quat").split()
    return {**{cube: (at[cube], down) for cube in ("red_cube", "green_cube", "blue_cube")},
            "basket": (at["basket"] + [0, 0, 0.085], down), "tray": (at["tray"] + [0, 0, 0.05], down),
            "bottle_a": (at["bottle_a"] + [0, 0, 0.09], side), "bottle_b": (at["bottle_b"] + [0, 0, 0.09], side),
            "glass": (at["glass"] + [0, 0, 0.06], side),
            "human": (at["human"], np.roll(np.array(human, dtype=float), -1))}


def cell_move(name: str) -> np.ndarray:
    """The joint path of the straight move (plan_move) from HOME to cell_poses()[name] and back."""
    home, pose = kinematics.fk(HOME), cell_poses()[name]
    there, back = plan_move(home, pose, Limits()), plan_move(pose, home, Limits())
    q = solve(there.position, there.orientation)
    return np.vstack([q, solve(back.position, back.orientation, q[-1])])


@pytest.mark.parametrize("name", list(cell_poses()))
def test_straight_moves_between_home_and_the_cells_objects_are_clear(checker, name):
    assert checker.first_contact(cell_move(name)) is None


def test_calls_from_several_threads_each_get_their_own_data(checker):
    """MuJoCo releases the GIL, so these run at once (threads sharing one MjData crashed MuJoCo)."""
    paths = [towards(delta) for delta, _, _ in FOLDS.values()] + [towards(np.zeros(6))]
    expected = [checker.first_contact(q) for q in paths]
    results, errors = {}, []

    def run(k):
        try:
            for _ in range(20):
                results.setdefault(k, []).append(checker.first_contact(paths[k % len(paths)]))
        except Exception as exc:   # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    for k, found in results.items():
        want = expected[k % len(paths)]
        assert all((c is None and want is None) or (c.sample, c.parts) == (want.sample, want.parts) for c in found)


@pytest.mark.parametrize("q, g", [(np.zeros((5, 5)), 0.0), (np.zeros((0, 6)), 0.0), (np.full((2, 6), np.nan), 0.0),
                                  (np.zeros((3, 6)), 900.0), (np.zeros((3, 6)), np.zeros(4))])
def test_bad_input_is_one_message(checker, q, g):
    with pytest.raises(ValueError, match="joint path|gripper"):
        checker.first_contact(q, g)
