"""The thesis' execution parameters (its Table 4.6) as settings: a skill's SPEED and ACC, the waypoints'
RADIUS, DIST_MIN_MM and DIST_MIN_RAD, each held to the thesis' range, with defaults inside it."""

from pathlib import Path

import numpy as np
import pytest

from bt_runtime.tree.loader import check_entries
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError, UserError
from drivers.execution import Fit, plan_move, time_path
from drivers.robot import EXECUTION_RANGES, Limits
from drivers.xarm.waypoints import Thinning, to_waypoints
from skills.library import SkillLibrary
from skills.nodes import Request, generate

ROOT = Path(__file__).resolve().parents[2]
DOWN = np.array([0.0, 1.0, 0.0, 0.0])


def test_the_waypoint_defaults_lie_in_the_thesis_ranges_and_a_setting_outside_is_refused():
    default = Thinning()
    for name, value in (("dist_min_mm", default.dist_min_mm), ("dist_min_deg", default.dist_min_deg),
                        ("blend_radius_mm", default.blend_radius_mm)):
        low, high = EXECUTION_RANGES[name]
        assert low <= value <= high, name
    assert Thinning.checked(dist_min_mm=30, blend_radius_mm=None) == Thinning(dist_min_mm=30.0)
    with pytest.raises(UserError, match=r"--dist-min-mm 5: must be 10 to 30 \(the thesis' range"):
        Thinning.checked(dist_min_mm=5)
    with pytest.raises(UserError, match="--blend-radius 31: must be 10 to 30"):
        Thinning.checked(blend_radius_mm=31)
    with pytest.raises(UserError, match="--dist-min-deg 0.5: must be 1 to 3"):
        Thinning.checked(dist_min_deg=0.5)


def test_coarser_thinning_gives_fewer_waypoints_blended_wider():
    limits = Limits()
    path = plan_move((np.array([0.35, -0.1, 0.3]), DOWN), (np.array([0.35, 0.2, 0.3]), DOWN), limits)
    fine, coarse = (to_waypoints(path, limits, Thinning(dist_min_mm=d, blend_radius_mm=r)) for d, r in ((10, 10), (30, 30)))
    assert 9 <= len(fine) <= 31 and len(coarse) <= len(fine) / 2.5
    steps = np.linalg.norm(np.diff([w.pose[:3] for w in coarse], axis=0), axis=1)
    assert steps[:-1].min() >= 30 - 1e-6 and max(w.radius for w in coarse) > 10


def test_a_skill_s_speed_and_acc_slow_its_motion_to_them():
    library = SkillLibrary(demos_dir=ROOT / "data" / "demos")
    model = library.model("pour", "dmp")

    class Arm:
        limits = Limits()

    def peak(fit):
        start = (model.default_start.position, model.default_start.rotation.as_quat())
        [part], _ = generate(Request(Arm(), model, start, None, model.mean_duration, "end", None, 0.0,
                                     None, "pour", fit=fit))
        path = time_path(part, Arm.limits, 0.01)   # as the driver times what the node hands it
        v = np.linalg.norm(np.diff(path.position, axis=0), axis=1) / np.diff(path.t)
        return v.max(), path.duration

    fast, slow = peak(Fit()), peak(Fit(speed=0.07, acc=0.3))
    assert slow[0] <= 0.07 * 1.001 and slow[1] > fast[1]


def test_a_skill_s_speed_outside_the_thesis_range_is_refused_when_the_tree_is_read(tmp_path):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nname: t\nroot: {Skill: {skill: pour, method: dmp, speed: 0.5}}\n")
    with pytest.raises(TreeError, match="speed"):
        check_entries(read_tree(tree), {})
