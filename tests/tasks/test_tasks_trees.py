"""Every tree validates; every task succeeds in MuJoCo for a fixed seed; eval repeats exactly for a seed."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from bt_runtime.cli.main import main
from bt_runtime.tree.treefile import read_tree
from drivers.evaluation import judges, trials
from drivers.evaluation.trials import Report, evaluate, run_trial
from drivers.sim.liquid import ML_PER_DROP

TREES = Path(__file__).resolve().parents[2] / "trees"
HRC = {"pour_drink_hrc.yaml", "prepare_mixture_hrc.yaml"}


def tree_files():
    return sorted(p for p in TREES.glob("*.yaml"))


@pytest.mark.parametrize("path", tree_files(), ids=lambda p: p.name)
def test_tree_validates(path, capsys):
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err


def test_the_task_trees_are_there():
    names = {p.name for p in tree_files()}
    assert {"common.yaml", "pick_and_place.yaml", "collect_objects.yaml", "pour_drink.yaml",
            "prepare_mixture.yaml"} <= names


# (tree, seed): seeds where eval measured success; a regression in any part of the chain fails these
TASKS = [("pick_and_place.yaml", 0), ("collect_objects.yaml", 0), ("pour_drink.yaml", 1),
         ("prepare_mixture.yaml", 100), ("pour_drink_hrc.yaml", 1000),
         ("prepare_mixture_hrc.yaml", 1)]  # the README's main job, with its seed


@pytest.mark.slow
@pytest.mark.parametrize("name,seed", TASKS, ids=[t[0] for t in TASKS])
def test_task_succeeds_in_mujoco(name, seed):
    trial = run_trial(read_tree(TREES / name), seed, {})
    assert trial.success, trial.causes
    assert all(all(v) for v in trial.subtasks.values())


@pytest.mark.slow
def test_the_worked_example_stacks_one_cube_on_the_other_from_a_folder_of_its_own():
    """docs/tasks.md's worked example: a tree outside trees/ built from the shared subtrees, judged by its
    own expect (on_top_of from the simulator's contacts)."""
    doc = read_tree(TREES / "examples" / "stack_cubes.yaml", include_dirs=[TREES])
    trial = run_trial(doc, 1, {})
    assert trial.success, trial.causes
    assert trial.subtasks == {"pick": [True], "stack": [True, True]}


@pytest.mark.slow
def test_collecting_in_a_stretched_cell_leaves_the_bottles_standing():
    """Level 1, seed 3003: the learned place carried each cube 15 cm above the table, through bottle_a's
    place, and knocked the bottle off the table (MuJoCo went unstable); the cubes now go over at `high`."""
    trial = run_trial(read_tree(TREES / "collect_objects.yaml"), 3003, {}, options={"randomize": 1})
    assert trial.success, trial.causes


@pytest.mark.slow
def test_a_tray_at_the_table_views_edge_is_found_from_the_other_view():
    """Level 1, seed 3020: the tray, moved towards the cubes, lies at the table view's edge, and its tag
    was never detected there ("FreeSpot: tray (tag 11) has not been seen"); FIND_SPOT then looks from the
    cubes' view."""
    trial = run_trial(read_tree(TREES / "pick_and_place.yaml"), 3020, {}, options={"randomize": 1})
    assert trial.success, trial.causes


@pytest.mark.slow
def test_a_retry_after_a_refused_place_keeps_the_cube_in_hand(monkeypatch):
    """A place refused before it moves (found at level 1, seed 3008, GMM-GMR's place: no joint solution at
    the basket's far corner, a model that later package versions train differently): the retry's PICK
    opened the gripper first and dropped the cube from 30 cm. Now the tree fails with the cause and the cube
    still in hand. The refusal is made certain here: every motion ending over the basket is refused as
    that one was, by the check the simulated arm runs on every trajectory."""
    from bt_runtime.core.backend import make_backend
    from bt_runtime.core.context import Context
    from bt_runtime.run.runner import Runner, tree_failure
    from bt_runtime.tree.loader import build_tree
    from drivers.robot import TrajectoryRefused
    from drivers.sim import robot as sim_robot

    backend = make_backend("sim", {"seed": 3008})
    basket, _ = backend.services["sim"].object_pose("basket")
    checked = sim_robot.check_trajectory

    def refusing_the_basket(traj, limits, **kwargs):
        if np.linalg.norm(np.asarray(traj.position)[-1, :2] - basket[:2]) < 0.12:
            raise TrajectoryRefused("sample 120 (t = 1.200 s): no joint solution for TCP position over the basket")
        return checked(traj, limits, **kwargs)
    monkeypatch.setattr(sim_robot, "check_trajectory", refusing_the_basket)
    try:
        tree = build_tree(read_tree(TREES / "collect_objects.yaml"), {"place_method": "gmm"},
                          Context(clock=backend.clock, services=backend.services, seed=3008))
        result = Runner(tree, rate=50, time_limit=300).run()
        assert result.status.name == "FAILURE"
        assert "no joint solution" in tree_failure(tree.root)
        assert backend.services["sim"].held() is not None
    finally:
        backend.close()


@pytest.mark.slow
def test_pour_drink_sees_a_glass_knocked_over_while_the_bottle_is_put_back():
    """Found at level 1, seed 3015 (the DMP side pick and GMM-GMR's place; since the scene check and the
    drinks' views, that place no longer sweeps the glass): putting bottle_a back knocked the glass over,
    which lost what was poured, and the tree, checking only the bottle, said SUCCESS. Here the glass is
    knocked over as the bottle is let go after the pour; the tree must see it."""
    import mujoco
    from scipy.spatial.transform import Rotation

    from bt_runtime.core.backend import arrange_cell, make_backend
    from bt_runtime.core.context import Context
    from bt_runtime.run.runner import Runner, tree_failure
    from bt_runtime.tree.loader import build_tree
    from drivers.sim import scene

    backend = make_backend("sim", {"seed": 1})
    try:
        cell = backend.services["sim"]

        class KnockTheGlassOver:
            done = False

            def start(self, tree, context):
                pass

            def tick(self, tree, ticks, now):
                if not self.done and cell.in_glass > 0 and cell.held() is None:
                    at, _ = cell.object_pose("glass")
                    scene.set_pose(cell.model, cell.data, "glass", at + [0.0, 0.0, 0.04],
                                   Rotation.from_euler("x", 90, degrees=True))
                    mujoco.mj_forward(cell.model, cell.data)
                    self.done = True

            def stop(self, tree, status):
                pass
        knock = KnockTheGlassOver()
        doc = read_tree(TREES / "pour_drink.yaml")
        arrange_cell(backend, doc.setup, "pour_drink.yaml")
        tree = build_tree(doc, {}, Context(clock=backend.clock, services=backend.services, seed=1))
        result = Runner(tree, rate=50, time_limit=300, observers=[knock]).run()
        assert knock.done
        assert result.status.name == "FAILURE" and "glass fell over" in tree_failure(tree.root), tree_failure(tree.root)
    finally:
        backend.close()


@pytest.mark.slow
@pytest.mark.parametrize("fill, top_up, poured", [(25, None, 17), (25, [], 15), (12, None, 2)])
def test_pour_drink_sees_that_a_bottle_short_of_full_poured_too_little(fill, top_up, poured):
    """The tilt pours the wanted 125 mL (20 drops) only from a full bottle: from one of 25 it pours 15, which the
    tree reported as SUCCESS until it looked into the glass. It now pours more at the next tilt of
    `top_up` (84 deg: 2 more); with none, it fails naming what it read. Under half of it (2 from a bottle of 12) is not
    poured again: more would go where the first went."""
    from bt_runtime.core.backend import arrange_cell, make_backend
    from bt_runtime.core.context import Context
    from bt_runtime.run.runner import Runner, tree_failure
    from bt_runtime.tree.loader import build_tree

    backend = make_backend("sim", {"seed": 3001})
    try:
        cell = backend.services["sim"]
        cell.liquid.reset({"bottle_a": fill, "bottle_b": 30})
        doc = read_tree(TREES / "pour_drink.yaml")
        arrange_cell(backend, doc.setup, "pour_drink.yaml")
        tree = build_tree(doc, {} if top_up is None else {"top_up": top_up},
                          Context(clock=backend.clock, services=backend.services, seed=3001))
        result = Runner(tree, rate=50, time_limit=300).run()
        assert cell.in_glass == cell.poured("bottle_a") == poured and cell.spilled == 0
        if top_up is None and fill == 25:   # 15, then 2 more at 84 deg: inside the tolerance (106 to 144 mL)
            assert result.status.name == "SUCCESS", tree_failure(tree.root)
        else:
            assert result.status.name == "FAILURE"
            read = re.search(r"([\d.]+) mL poured into the glass for 125 wanted", tree_failure(tree.root))
            assert read and float(read.group(1)) == pytest.approx(poured * ML_PER_DROP, abs=0.05), tree_failure(tree.root)
    finally:
        backend.close()


@pytest.mark.slow
def test_a_failed_task_is_judged_failed_with_its_cause():
    # a pick of an object the glossary knows but gives no grasp (the basket); the glass, once the example,
    # is found from the table view and put on the tray
    trial = run_trial(read_tree(TREES / "pick_and_place.yaml"), 0, {"object": "basket"})
    assert not trial.success and trial.tree_status == "FAILURE"
    assert any("basket" in cause for cause in trial.causes), trial.causes


@pytest.mark.slow
def test_the_report_is_json_whatever_types_a_judge_uses(monkeypatch):
    """`eval --json` crashed when a judge's check was a numpy comparison (a numpy bool)."""
    class NumpyJudge(judges.Judge):
        def verdict(self, tree_ok):
            return judges.Verdict({"place": [np.float64(1.0) > 2.0]}, ["numpy says no"])
    monkeypatch.setattr(trials, "Judge", NumpyJudge)
    trial = run_trial(read_tree(TREES / "pick_and_place.yaml"), 0, {"object": "glass"})
    report = Report("pick_and_place", 0, [trial]).as_dict()
    assert json.loads(json.dumps(report))["results"][0]["subtasks"] == {"place": [False]}


@pytest.mark.slow
def test_eval_repeats_exactly_for_a_seed():
    doc = read_tree(TREES / "pick_and_place.yaml")
    first, second = (evaluate(doc, 1, seed=7).as_dict() for _ in range(2))
    for report in (first, second):
        report.pop("wall_time_per_trial")
    assert first == second
    assert first["trials"] == 1 and set(first["ssr"]) == {"pick", "place"}


@pytest.mark.slow
def test_no_answer_from_the_person_takes_the_safe_branch():
    """The bottle, held out to be uncorked, gets no answer: it is put back where it stood, upright, corked."""
    trial = run_trial(read_tree(TREES / "pour_drink_hrc.yaml"), 0, {"timeout": 2}, options={"human": "silent"})
    assert not trial.success and trial.tree_status == "FAILURE"
    assert trial.subtasks["pick"] == [True] and trial.subtasks["pour"] == [False, False, True]  # nothing spilled
    assert trial.subtasks["place"] == [False, True, True]   # not with the person; still corked, standing
    assert any("no answer within 2 s" in c for c in trial.causes)
