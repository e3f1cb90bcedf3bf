"""The expect: predicates on a real simulated cell (objects put where a test wants them), their building
from a tree file (references, bad names and arguments), and eval judging a tree by its own expect:."""

import textwrap

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import UserError
from drivers.evaluation.judges import Judge
from drivers.evaluation.trials import run_trial
from drivers.sim import scene
from drivers.sim.cell import HANDED_OVER
from drivers.sim.liquid import FILL


def put(cell, name, xyz, rotation=None):
    scene.set_pose(cell.model, cell.data, name, np.asarray(xyz, float), rotation or Rotation.identity())
    mujoco.mj_forward(cell.model, cell.data)


def tree(tmp_path, expect: str, blackboard: str = "{object: red_cube, target: tray}", name="custom"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(f"""\
        version: 1
        name: {name}
        blackboard: {blackboard}
        """) + expect + "root: {Wait: {seconds: 0.2}}\n")
    return read_tree(path)


def verdict(cell, doc, board=None, ticks=3):
    judge = Judge(cell, doc.expect, {**doc.blackboard, **(board or {})})
    for i in range(ticks):
        judge.tick(0.02 * i)
    return judge.verdict(True)


PLACE = "expect:\n  place:\n    - placed: {object: \"{object}\", target: \"{target}\"}\n"


def test_placed_follows_the_object_on_and_off_the_target(cell, tmp_path):
    doc = tree(tmp_path, PLACE)
    tray, _ = cell.object_pose("tray")
    put(cell, "red_cube", tray + [0.03, 0.02, 0.03])
    assert verdict(cell, doc).subtasks == {"place": [True]}
    put(cell, "red_cube", tray + [0.0, 0.12, 0.02])   # beside the tray
    v = verdict(cell, doc)
    assert v.subtasks == {"place": [False]} and "red_cube not on/in the tray" in v.causes[0]
    # the target comes from the blackboard: the same cube is not in the basket
    put(cell, "red_cube", tray + [0.03, 0.02, 0.03])
    assert verdict(cell, doc, {"target": "basket"}).subtasks == {"place": [False]}


def test_upright_with_person_and_capped(cell, tmp_path):
    doc = tree(tmp_path, textwrap.dedent("""\
        expect:
          place:
            - upright: {object: bottle_a}
          hand:
            - with_person: {object: glass}
          close:
            - capped: {container: glass}
        """))
    at, _ = cell.object_pose("bottle_a")
    assert verdict(cell, doc).subtasks == {"place": [True], "hand": [False], "close": [True]}
    put(cell, "bottle_a", at + [0, 0, 0.05], Rotation.from_euler("x", 30, degrees=True))
    put(cell, "glass", [*HANDED_OVER, 0.0])
    cell.given.add("glass")          # as cell.take records it: the person took it from the gripper
    cell.remove_cap("glass")
    v = verdict(cell, doc)
    assert v.subtasks == {"place": [False], "hand": [True], "close": [False]}
    assert any("tilted 30 deg" in c for c in v.causes) and any("glass not capped" in c for c in v.causes)


def test_a_cube_is_upright_on_any_face_a_bottle_only_on_its_base(cell, tmp_path):
    doc = tree(tmp_path, "expect:\n  stand:\n    - upright: {object: red_cube}\n    - upright: {object: bottle_a}\n")
    cube, _ = cell.object_pose("red_cube")
    bottle, _ = cell.object_pose("bottle_a")
    side = Rotation.from_euler("x", 90, degrees=True)
    put(cell, "red_cube", cube, side)
    put(cell, "bottle_a", bottle + [0, 0, 0.04], side)
    v = verdict(cell, doc)
    assert v.subtasks == {"stand": [True, False]} and "tilted 90 deg" in v.causes[0]
    put(cell, "red_cube", cube + [0, 0, 0.008], Rotation.from_euler("y", 45, degrees=True))
    assert verdict(cell, doc).subtasks["stand"][0] is False   # on an edge


def test_near_its_start_or_another_object(cell, tmp_path):
    doc = tree(tmp_path, "expect:\n  place:\n    - near: {object: bottle_a, of: start, within: 0.02}\n"
                         "    - near: {object: bottle_a, of: glass, within: 0.05}\n")
    judge = Judge(cell, doc.expect, doc.blackboard)   # built before the run: the start is where it stands now
    start, _ = cell.object_pose("bottle_a")
    glass, _ = cell.object_pose("glass")
    put(cell, "bottle_a", start + [0.015, 0.0, 0.0])
    assert judge.verdict(True).subtasks == {"place": [True, False]}
    put(cell, "bottle_a", glass + [0.0, 0.1, 0.0])
    v = judge.verdict(True)
    assert v.subtasks == {"place": [False, False]} and "bottle_a 100 mm from the glass (within 50 mm)" in v.causes[1]
    put(cell, "bottle_a", glass + [0.0, 0.04, 0.0])
    assert judge.verdict(True).subtasks["place"][1]


def test_quantities_each_over_a_recipe_and_spills(cell, tmp_path):
    doc = tree(tmp_path, textwrap.dedent("""\
        expect:
          pour:
            - each: {items: "{recipe}", as: drink, expect: {poured: {bottle: "{drink.bottle}", quantity: "{drink.quantity}"}}}
            - contains: {quantity: 212, tolerance: 0.1}
            - not_spilled
        """), "{recipe: [{bottle: bottle_a, quantity: 130}, {bottle: bottle_b, quantity: 85}]}")   # mL: 20 and 13 drops
    cell.liquid.remaining.update(bottle_a=FILL - 21, bottle_b=FILL - 13)
    cell.liquid.in_glass = 34
    assert verdict(cell, doc).subtasks == {"pour": [True, True, True, True]}
    cell.liquid.remaining["bottle_b"] = FILL - 9     # 58 mL for 85: off by more than 15 %
    cell.liquid.spilled = 1
    v = verdict(cell, doc)
    assert v.subtasks == {"pour": [True, False, True, False]}
    assert "bottle_b: 58 mL (9 drops) poured for 85 mL wanted" in v.causes[0]
    assert "6 mL (1 drops) spilled" in v.causes[1]


def test_held_and_shaken_need_the_gripper(cell, tmp_path):
    doc = tree(tmp_path, "expect:\n  pick:\n    - held: {object: \"{object}\"}\n  shake:\n    - shaken\n")
    v = verdict(cell, doc, ticks=50)
    assert v.subtasks == {"pick": [False], "shake": [False]}
    assert "red_cube never held" in v.causes[0] and "glass never held" in v.causes[1]


@pytest.mark.parametrize("expect,message", [
    ("  place:\n    - placd: {object: red_cube, target: tray}\n", "unknown predicate 'placd' (did you mean 'placed'"),
    ("  place:\n    - placed: {object: red_cube, targt: tray}\n", "placed: unknown argument 'targt'"),
    ("  place:\n    - placed: {object: red_cube, target: glass}\n", "'target' must be one of tray, basket"),
    ("  place:\n    - placed: {object: \"{nothing}\", target: tray}\n", "blackboard entry '/nothing' is not set"),
    ("  place:\n    - placed: {object: red_cube}\n", "missing argument 'target'"),
    ("  pour:\n    - poured: {bottle: bottle_a, quantity: -1}\n", "'quantity' must be a number >= 0"),
])
def test_a_bad_predicate_is_named_with_its_file_and_line(cell, tmp_path, expect, message):
    doc = tree(tmp_path, "expect:\n" + expect)
    with pytest.raises(UserError) as err:
        Judge(cell, doc.expect, doc.blackboard)
    assert message in str(err.value) and f"{tmp_path / 'custom.yaml'}:6:" in str(err.value)


def test_eval_judges_a_tree_by_its_own_expect(tmp_path):
    # the cube stays where the scene put it: the tree succeeds, its expect says the task failed
    doc = tree(tmp_path, PLACE + "  stand:\n    - upright: {object: bottle_a}\n")
    trial = run_trial(doc, 5, {})
    assert trial.tree_status == "SUCCESS" and not trial.success
    assert trial.subtasks == {"place": [False], "stand": [True]}
    assert trial.causes == [trial.causes[0]] and "red_cube not on/in the tray" in trial.causes[0]
    bare = tree(tmp_path, "", name="bare")
    assert bare.expect is None
    trial = run_trial(bare, 5, {})
    assert trial.success and trial.subtasks == {}
