"""What a thesis reader compares: the thesis preset's rows per task, SSR counted per trial as in Tables
5.5 and 5.7, the methods each subtask ran with, a shake judged against its demonstrations, and the
generated table of `eval-thesis`."""

import datetime
import re
from pathlib import Path

import numpy as np
import pytest

from bt_runtime.cli.main import main
from bt_runtime.cli.presets import read_preset, with_preset
from bt_runtime.core.blackboard import Overrides
from bt_runtime.tree.loader import check_entries
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import UserError
from bt_runtime.util.fileio import provenance, write_block
from drivers.evaluation.predicates import Shaken
from drivers.evaluation.thesis import table, thesis_rows
from drivers.evaluation.trials import Report, TrialResult
from skills.library import SkillLibrary

ROOT = Path(__file__).resolve().parents[2]
TREES = ROOT / "trees"


def test_the_thesis_preset_gives_each_task_tree_the_methods_of_tables_5_6_and_5_8():
    expected = {"pick_and_place": {"pick_method": "gmm", "place_method": "gmm"},
                "collect_objects": {"pick_method": "dmp", "place_method": "dmp"},
                "pour_drink": {"bottle_pick_method": "gmm", "place_method": "gmm", "pour_method": "dmp"},
                "prepare_mixture": {"bottle_pick_method": "dmp", "glass_pick_method": "dmp", "place_method": "dmp",
                                    "pour_method": "dmp", "shake_method": "replay"}}
    rows = read_preset("thesis")
    assert {task: rows[task] for task in expected} == expected
    for task in rows:   # every row's keys are its tree's own (a misspelt one would be refused)
        doc = read_tree(TREES / f"{task}.yaml")
        entries = with_preset("thesis", doc.name, Overrides({"pour_method": "gmm"}, {"pour_method": "--set"})
                              if "pour_method" in rows[task] else {})
        check_entries(doc, entries)
        assert entries.origins[next(iter(rows[task]))] == f"--preset thesis ({task})"
    over = with_preset("thesis", "pour_drink", Overrides({"pour_method": "gmm"}, {"pour_method": "--set pour_method"}))
    assert over["pour_method"] == "gmm" and over["place_method"] == "gmm"   # --set goes over the preset


def test_a_preset_without_the_trees_row_or_given_to_set_is_refused(tmp_path, capsys):
    with pytest.raises(UserError, match="no row for tree 'custom' .rows: pick_and_place, collect_objects"):
        with_preset("thesis", "custom", {})
    with pytest.raises(UserError, match="no preset file .*nope.yaml .presets here: thesis"):
        with_preset("nope", "pick_and_place", {})
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nname: t\nroot: Success\n")
    assert main(["run", str(tree), "--robot", "none", "--set", f"@{ROOT / 'data/presets/thesis.yaml'}"]) == 2
    assert "a preset with a row per task: give it as --preset" in capsys.readouterr().err
    assert main(["run", str(TREES / "pick_and_place.yaml"), "--robot", "none", "--preset", "thesis",
                 "--set", "pik_method=gmm"]) == 2
    assert "did you mean 'pick_method'" in capsys.readouterr().err


def trial(seed, subtasks, methods=None, success=None):
    ok = all(all(v) for v in subtasks.values()) if success is None else success
    return TrialResult(seed, ok, subtasks, [], "SUCCESS", 1.0, 1.0, methods or {})


def test_ssr_counts_a_trial_as_the_thesis_does_and_names_the_methods_that_ran():
    report = Report("t", 0, [
        trial(0, {"pick": [True, True], "pour": [True, False]}, {"pick_side": ["dmp"], "pour": ["dmp"]}),
        trial(1, {"pick": [True, True], "pour": [True, True]}, {"pick_side_glass": ["gmm"], "pour": ["dmp"]}),
        TrialResult(2, False, {}, ["trial raised"], "ERROR", 0.0, 0.0),   # judged nothing: fails every subtask
        trial(3, {"pick": [True, True], "pour": [True, True], "place": [True]}, {}),
    ]).as_dict()
    assert report["ssr"] == {"pick": 0.75, "place": 0.25, "pour": 0.5}   # all of its checks, per trial
    assert report["check_rate"] == {"pick": 1.0, "place": 1.0, "pour": 5 / 6}
    assert report["methods"] == {"pick": "dmp+gmm", "place": "scripted", "pour": "dmp"}
    assert report["skills"] == {"pick_side": ["dmp"], "pour": ["dmp"], "pick_side_glass": ["gmm"]}


class ShakenGlass:
    """What Shaken reads of a cell: the glass held and capped, oscillating at `f` Hz by `a` m along y."""

    def __init__(self, f, a):
        self.f, self.a, self.now = f, a, 0.0

    def held(self):
        return "glass"

    def is_capped(self, name):
        return True

    def object_pose(self, name):
        return np.array([0.4, self.a * np.sin(2 * np.pi * self.f * self.now), 0.3]), np.array([0, 0, 0, 1.0])


@pytest.mark.parametrize("scale_f,scale_a,ok,says", [
    (1.0, 1.0, True, ""), (1.0, 0.6, False, "amplitude 3.4 mm against the demos' 5.7"),
    (1.2, 1.0, False, "frequency 2.76 Hz against the demos' 2.30"), (1.0, 1.08, True, "")])
def test_a_shake_like_its_demonstrations_is_within_ten_percent_of_their_frequency_and_amplitude(
        scale_f, scale_a, ok, says):
    library = SkillLibrary()
    f, a = library.oscillation("shake")
    assert 2.0 < f < 2.6 and 0.0049 < a < 0.0066   # the demos' 4.9 to 6.6 mm
    cell = ShakenGlass(f * scale_f, a * scale_a)
    check = Shaken(cell, {"skills": library}, object="glass", seconds=0.5, capped=True, like="shake", tolerance=0.1)
    for k in range(400):   # 8 s at 50 Hz, the shake skill running from 1 s to 7 s
        cell.now = 0.02 * k
        check.running = frozenset({"shake"} if 1.0 <= cell.now < 7.0 else ())
        check.tick(cell.now)
    result = check.result()
    assert result[0] is ok and says in result[1]


def test_a_shake_is_measured_while_the_shake_skill_runs_and_not_by_another():
    cell, library = ShakenGlass(2.3, 0.0057), SkillLibrary()
    check = Shaken(cell, {"skills": library}, object="glass", seconds=0.5, capped=True, like="shake", tolerance=0.1)
    for k in range(400):
        cell.now = 0.02 * k
        check.running = frozenset({"pour"})
        check.tick(cell.now)
    assert check.result() == (False, "glass not shaken by skill 'shake' (it never ran while it was held)")


def test_a_generated_block_in_the_project_names_its_commit():
    assert re.fullmatch(r"`make results` at [0-9a-f]{7,40}(-dirty)?, \d{4}-\d\d-\d\d:",
                        provenance("make results", Path(__file__).parent))


def test_the_document_being_written_does_not_make_its_own_stamp_dirty(tmp_path):
    import subprocess

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)
    git("init", "-q")
    doc, other = tmp_path / "doc.md", tmp_path / "other.py"
    doc.write_text("a\n")
    other.write_text("b\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c")
    doc.write_text("a table written\n")   # a command writing its second table into the same document
    assert "-dirty" not in provenance("cmd", tmp_path, doc)
    other.write_text("changed\n")
    assert "-dirty," in provenance("cmd", tmp_path, doc)


def test_eval_thesis_prints_the_thesis_rows_beside_ours_and_writes_only_its_block(tmp_path):
    rows = thesis_rows()
    assert rows["collect_objects"] == {"table": "5.5", "n_exp": 15, "tsr": 0.733, "ssr": {"pick": 0.733, "place": 1.0}}
    ours = {task: {"trials": 2, "tsr": 0.5, "ssr": {"pick": 1.0, "place": 0.5, "pour": 0.5},
                   "methods": {"pick": "gmm", "place": "gmm"}, "false_successes": 0} for task in rows}
    text = table(rows, ours)
    assert "| collect_objects | 5.5 | 15 / 2 | 73% / 50% | 73% / 100% | 100% / 50% | - | pick gmm, place gmm | 0 |" in text
    assert "| pour_drink | 5.7 | 10 / 2 | 90% / 50% | 100% / 100% | 90% / 50% | 90% / 50% |" in text
    doc = tmp_path / "results.md"
    doc.write_text("# Results\nbefore\n<!-- b -->\nold\n<!-- e -->\nafter\n")
    write_block(doc, "<!-- b -->", "<!-- e -->", text, "bt-runtime eval-thesis")
    stamp = f"`bt-runtime eval-thesis` at unknown, {datetime.date.today().isoformat()}:"   # tmp_path: no checkout
    assert doc.read_text() == f"# Results\nbefore\n<!-- b -->\n{stamp}\n\n{text}\n<!-- e -->\nafter\n"
    doc.write_text("<!-- e -->\n<!-- b -->\n")
    with pytest.raises(UserError, match="must both be there, in that order"):
        write_block(doc, "<!-- b -->", "<!-- e -->", text, "bt-runtime eval-thesis")
