"""Randomised cells: a seed repeats exactly, and each perturbation reaches what it perturbs (in MuJoCo)."""

from dataclasses import fields
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime import UserError
from bt_runtime.cli.main import main
from bt_runtime.core.backend import make_backend
from bt_runtime.core.clock import SteppedClock
from bt_runtime.hri.channel import REFUSED, HriChannel
from bt_runtime.tree.treefile import read_tree
from drivers import kinematics
from drivers.evaluation import evaluate
from drivers.sim import randomize, scene
from drivers.sim.human import SimHuman
from drivers.sim.liquid import FILL
from perception.markers import MarkerNoise, detect_markers

LOOK_AT_CUBES = ([0.36, -0.22, 0.40], [0.7071, -0.7071, 0.0, 0.0])


def _same(a: randomize.Draw, b: randomize.Draw) -> bool:
    return (np.array_equal(a.T_mount_error, b.T_mount_error) and a.focal_scale == b.focal_scale
            and np.array_equal(a.principal_offset, b.principal_offset)
            and (a.friction, a.mass, a.fill) == (b.friction, b.mass, b.fill))


def test_a_seed_repeats_and_another_differs():
    level = randomize.LEVELS[2]
    assert _same(randomize.draw(level, 7), randomize.draw(level, 7))
    assert not _same(randomize.draw(level, 7), randomize.draw(level, 8))


def test_the_drawn_errors_have_the_level_s_size():
    for n, level in randomize.LEVELS.items():
        d = randomize.draw(level, 3)
        assert np.linalg.norm(d.T_mount_error[:3, 3]) * 1000 == pytest.approx(level.hand_eye_mm), n
        angle = np.degrees(Rotation.from_matrix(d.T_mount_error[:3, :3]).magnitude())
        assert angle == pytest.approx(level.hand_eye_deg), n
        assert abs(d.focal_scale - 1) <= level.focal_pct / 100 + 1e-12
        assert all(FILL * (1 - level.fill_pct / 100) - 0.5 <= f <= FILL for f in d.fill.values())
    zero = randomize.draw(randomize.LEVELS[0], 3)
    assert not zero.changes_anything and np.array_equal(zero.T_mount_error, np.eye(4))


def test_scenario_files_override_a_level_and_bad_ones_say_where(tmp_path):
    good = tmp_path / "s.yaml"
    good.write_text("level: 1\nhand_eye_mm: 9\n")
    level = randomize.spec(str(good))
    assert level.hand_eye_mm == 9 and level.dropout_pct == randomize.LEVELS[1].dropout_pct
    bad = tmp_path / "bad.yaml"
    bad.write_text("hand_eye_cm: 1\n")
    with pytest.raises(randomize.ScenarioError, match=r"bad.yaml: unknown field 'hand_eye_cm'"):
        randomize.spec(str(bad))
    for field, value in (("dropout_pct", "150"), ("spread_pct", "1.0e+300"), ("human_delay_s", ".inf"),
                         ("hand_eye_mm", ".nan"), ("mass_pct", "100"), ("corner_px", "-1")):
        bad.write_text(f"{field}: {value}\n")
        with pytest.raises(randomize.ScenarioError, match=rf"bad.yaml: {field} must be a number from 0 to"):
            randomize.spec(str(bad))
    with pytest.raises(randomize.ScenarioError, match="level must be one of 0, 1, 2"):
        randomize.spec("3")
    with pytest.raises(UserError, match="cannot build the simulated cell: randomize: scenario file .*missing.yaml:1:1: cannot read file"):
        make_backend("sim", {"seed": 1, "randomize": str(tmp_path / "missing.yaml")})


def test_a_scenario_s_layout_seed_stands_the_objects_alike_in_every_trial_and_draws_the_rest(tmp_path):
    one = tmp_path / "one.yaml"
    one.write_text("level: 1\nspread_pct: 200\nlayout_seed: 3009\n")

    def cell(seed, randomize_as):
        backend = make_backend("sim", {"seed": seed, "randomize": randomize_as})
        try:
            data = backend.services["sim"].data
            return data.body("red_cube").xpos.copy(), backend.services["randomization"].focal_scale
        finally:
            backend.close()
    (at_a, focal_a), (at_b, focal_b) = cell(3000, str(one)), cell(3001, str(one))
    assert np.allclose(at_a, at_b) and focal_a != focal_b                  # one cell, its camera drawn per trial
    wide = Path(__file__).resolve().parents[2] / "data" / "scenarios" / "wide_layout.yaml"
    assert np.allclose(at_a, cell(3009, str(wide))[0])   # the cell seed 3009 draws in the wide layout
    for value in ("-1", "1.5", "true"):
        one.write_text(f"layout_seed: {value}\n")
        with pytest.raises(randomize.ScenarioError, match="one.yaml: layout_seed must be a whole number"):
            randomize.spec(str(one))


def test_every_field_of_a_level_has_a_maximum_the_levels_keep():
    names = {f.name for f in fields(randomize.Level)} - {"layout_seed"}   # a scenario's choice of cell, not a range
    assert set(randomize.MAXIMA) == names
    for level in randomize.LEVELS.values():
        assert all(0 <= getattr(level, name) <= randomize.MAXIMA[name] for name in names)


def _look_and_locate(options: dict, name: str = "red_cube") -> np.ndarray:
    """The position vision gives for `name` with the arm held at the cubes' survey pose."""
    backend = make_backend("sim", {"seed": 4, **options})
    try:
        cell, vision = backend.services["sim"], backend.services["vision"]
        q = kinematics.ik(*LOOK_AT_CUBES, kinematics.HOME)
        cell.data.qpos[:6] = q
        cell.data.ctrl[:6] = q
        mujoco.mj_forward(cell.model, cell.data)
        vision.step()
        return vision.locate(name).position.copy()
    finally:
        backend.close()


def test_the_simulated_camera_is_mounted_off_by_the_hand_eye_error(tmp_path):
    scenario = tmp_path / "mount.yaml"
    scenario.write_text("hand_eye_mm: 8\n")
    exact = _look_and_locate({})
    shifted = _look_and_locate({"randomize": str(scenario)})
    d = randomize.draw(randomize.spec(str(scenario)), 4)
    # the camera really is 8 mm off where vision believes it: what it sees moves the other way
    R_base_cam = Rotation.from_quat(LOOK_AT_CUBES[1]).as_matrix()  # optical axes = TCP axes
    expected = exact - R_base_cam @ d.T_mount_error[:3, 3]
    assert np.linalg.norm(shifted - exact) == pytest.approx(0.008, abs=0.0015)
    assert np.linalg.norm(shifted - expected) < 0.0015


def test_the_hand_eye_file_moves_the_simulated_camera_too(tmp_path):
    hand_eye = tmp_path / "hand_eye.yaml"
    hand_eye.write_text("cameras:\n  wrist_cam: {parent: tcp, translation: [0.08, 0.0, -0.11]}\n")
    # camera and belief both moved 10 mm: the objects stay where they are
    assert np.linalg.norm(_look_and_locate({"hand_eye": str(hand_eye)}) - _look_and_locate({})) < 0.0015


def test_believed_intrinsics_and_physics_of_a_level():
    backend = make_backend("sim", {"seed": 5, "randomize": 2})
    try:
        cell, d = backend.services["sim"], backend.services["randomization"]
        K = backend.services["vision"].camera.read().K
        f = (480 / 2) / np.tan(np.radians(cell.model.camera("wrist_cam").fovy[0]) / 2)
        assert K[0, 0] == pytest.approx(f * d.focal_scale) and K[0, 2] == pytest.approx(319.5 + d.principal_offset[0])
        fresh = make_backend("sim", {"seed": 5})
        try:
            m0, m1 = fresh.services["sim"].model, cell.model
            glass = m0.body("glass").id
            assert m1.body_mass[glass] == pytest.approx(m0.body_mass[glass] * d.mass["glass"])
            geoms = m0.geom_bodyid == glass
            assert np.allclose(m1.geom_friction[geoms, 0], m0.geom_friction[geoms, 0] * d.friction["glass"])
            assert cell.liquid.remaining == d.fill and cell.poured("bottle_a") == 0
            # the layout: the scene's own seeded offsets, stretched by 1 + spread
            nominal_xy = np.array(scene.PLACEMENT["red_cube"][0])
            off0 = fresh.services["sim"].object_pose("red_cube")[0][:2] - nominal_xy
            off1 = cell.object_pose("red_cube")[0][:2] - nominal_xy
            assert np.allclose(off1, off0 * (1 + d.level.spread_pct / 100), atol=1e-6)
        finally:
            fresh.close()
    finally:
        backend.close()


def test_marker_noise_drops_and_shifts_detections_repeatably():
    cell_backend = make_backend("sim", {"seed": 4})
    try:
        cell, vision = cell_backend.services["sim"], cell_backend.services["vision"]
        q = kinematics.ik(*LOOK_AT_CUBES, kinematics.HOME)
        cell.data.qpos[:6] = q
        mujoco.mj_forward(cell.model, cell.data)
        frame = vision.camera.read()
    finally:
        cell_backend.close()
    sizes = vision.glossary.marker_sizes()

    def detect(noise):
        return {m.id: m.T_cam_tag[:3, 3] for m in detect_markers(frame.rgb, frame.K, frame.dist, sizes, noise=noise)}
    clean = detect(None)
    assert clean and detect(MarkerNoise(dropout=1.0, seed=1)) == {}
    noisy, again = detect(MarkerNoise(corner_px=0.5, seed=1)), detect(MarkerNoise(corner_px=0.5, seed=1))
    assert all(np.array_equal(noisy[i], again[i]) for i in noisy)
    assert max(np.linalg.norm(noisy[i] - clean[i]) for i in clean) > 1e-4


def test_the_randomised_person_refuses_and_takes_its_time():
    clock = SteppedClock()
    channel = HriChannel(clock)
    clock.add_stepper(SimHuman(None, channel, delay=0.1, jitter=0.0, refusal=1.0, seed=1).step)
    req = channel.request("Ready?", 5)
    for _ in range(20):
        clock.wait(0.01)
    assert channel.get(req.id).state == REFUSED and "busy" in channel.get(req.id).reason
    backend = make_backend("sim", {"seed": 1, "randomize": 2})
    try:
        person = next(s.__self__ for s in backend.clock._steppers if isinstance(getattr(s, "__self__", None), SimHuman))
        assert (person.delay, person.refusal) == (randomize.LEVELS[2].human_delay_s, randomize.LEVELS[2].refusal_pct / 100)
    finally:
        backend.close()


def test_docs_carry_the_level_table():
    assert randomize.describe() in (Path(__file__).parents[2] / "docs" / "tasks.md").read_text()


@pytest.mark.slow
def test_eval_at_a_level_repeats_exactly_for_a_seed(capsys):
    doc = read_tree(Path(__file__).parents[2] / "trees" / "pick_and_place.yaml")
    first, second = (evaluate(doc, 1, seed=7, options={"randomize": "2"}).as_dict() for _ in range(2))
    for report in (first, second):
        report.pop("wall_time_per_trial")
    assert first == second
    assert main(["eval", "trees/pick_and_place.yaml", "--randomize", "7"]) != 0
    assert "randomize: level must be one of 0, 1, 2" in capsys.readouterr().err


def test_run_takes_randomize_as_eval_does(capsys):
    from bt_runtime.cli.main import build_parser

    args = build_parser().parse_args(["run", "trees/pick_and_place.yaml", "--randomize", "2"])
    backend = make_backend("sim", {"seed": 5, "args": args})
    try:
        drawn = backend.services["randomization"]
        assert drawn.level == randomize.LEVELS[2] and _same(drawn, randomize.draw(randomize.LEVELS[2], 5))
    finally:
        backend.close()
    assert main(["run", "trees/pick_and_place.yaml", "--randomize", "7"]) == 2
    assert "randomize: level must be one of 0, 1, 2" in capsys.readouterr().err
