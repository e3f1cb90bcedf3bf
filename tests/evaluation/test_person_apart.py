"""A trial in which the simulated person helps with none of the requests is reported apart from TSR (not the
robot's failure, and not hidden); one in which they helped once, or were never asked, is the robot's."""

import textwrap

from bt_runtime.treefile import read_tree
from drivers.evaluation.cli import summary
from drivers.evaluation.trials import Report, run_trial

ASK = "AskHuman: {prompt: hold the glass, timeout: 2}"


def tree(tmp_path, root: str, name: str):
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(f"""\
        version: 2
        name: {name}
        root:
          {root}
        """))
    return read_tree(path)


def test_a_person_who_refuses_or_never_answers_is_counted_apart(tmp_path):
    ask = tree(tmp_path, f"Retry: {{attempts: 2, child: {{{ASK}}}}}", "ask")
    refused = run_trial(ask, 1, {}, time_limit=30, options={"human": "refuse"})
    silent = run_trial(ask, 2, {}, time_limit=30, options={"human": "silent"})
    helped = run_trial(ask, 3, {}, time_limit=30, options={"human_delay": 0.1, "human_jitter": 0.0})
    assert not refused.success and refused.person == "the person helped with none of the 2 requests (2 refused)"
    assert not silent.success and silent.person == "the person helped with none of the 2 requests (2 expired)"
    assert helped.success and helped.person == ""
    report = Report("ask", 1, [refused, silent, helped]).as_dict()
    assert report["tsr"] == 1.0 and report["blocked_by_person"] == 2 and report["blocked_by_person_seeds"] == [1, 2]
    text = summary(report)
    assert "TSR 1.00 over 1 trials" in text and "2 more the person refused wholly, apart: 1, 2" in text
    assert "seed 1: apart: the person helped with none of the 2 requests (2 refused)" in text


def test_a_failure_after_the_person_helped_or_without_a_request_is_the_robots(tmp_path):
    after_help = tree(tmp_path, f"Sequence: {{children: [{{{ASK}}}, Failure]}}", "after_help")
    trial = run_trial(after_help, 1, {}, time_limit=30, options={"human_delay": 0.1, "human_jitter": 0.0})
    assert not trial.success and trial.person == ""
    alone = run_trial(tree(tmp_path, "Failure", "alone"), 1, {}, time_limit=30, options={"human": "refuse"})
    assert not alone.success and alone.person == ""
    report = Report("t", 1, [trial, alone]).as_dict()
    assert report["tsr"] == 0.0 and report["blocked_by_person"] == 0
