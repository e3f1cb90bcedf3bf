"""eval in parallel: the same reports as a serial run, a dead worker named by its trial's seed, Ctrl-C
stopping the workers, sweeps, and Ray where it is installed."""

import json
import multiprocessing
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from bt_runtime.cli.main import main
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import UserError
from drivers.evaluation import trials
from drivers.evaluation.cli import parse_sweeps, settings
from drivers.evaluation.trials import evaluate
from drivers.evaluation.workers import TrialCrashed, run_jobs

TREES = Path(__file__).resolve().parents[2] / "trees"


def square(seed: int, pause: float = 0.0, die: int | None = None, fail: int | None = None,
           started: str | None = None):
    """A stand-in trial: writes its seed into folder `started`, sleeps `pause`, kills its own process at
    seed `die`, raises at seed `fail`; returns the seed's square and the process it ran in."""
    if started:
        (Path(started) / str(seed)).touch()
    time.sleep(pause)
    if seed == die:
        os.kill(os.getpid(), signal.SIGKILL)
    if seed == fail:
        raise ValueError(f"no square for {seed}")
    return seed * seed, os.getpid()


def without_wall_times(report: dict) -> dict:
    report.pop("wall_time_per_trial")
    return report


# a motion over the seeded layout, judged: a whole task adds nothing to what is compared, and takes 5 times as long
MOVE = """\
version: 2
name: move
expect:
  stay:
    - near: {object: red_cube, of: start, within: 0.001}
root:
  MoveTo: {pose: {position: [0.40, 0.0, 0.32], rpy_deg: [180, 0, 0]}}
"""


@pytest.mark.slow
def test_parallel_eval_reports_what_a_serial_one_does(tmp_path):
    tree = tmp_path / "move.yaml"
    tree.write_text(MOVE)
    serial, parallel = tmp_path / "serial.json", tmp_path / "parallel.json"
    for out, workers in ((serial, "1"), (parallel, "2")):
        assert main(["eval", str(tree), "--trials", "3", "--seed", "4", "--workers", workers, "--json", str(out)]) == 0
    first, second = (without_wall_times(json.loads(p.read_text())) for p in (serial, parallel))
    assert first == second
    assert [r["seed"] for r in second["results"]] == [4, 5, 6] and second["tsr"] == 1.0


@pytest.mark.slow
def test_jobs_run_in_parallel_and_come_back_by_index():
    results = dict(run_jobs(square, [{"seed": s, "pause": 0.5} for s in range(4)], workers=2))
    assert {i: r[0] for i, r in results.items()} == {i: i * i for i in range(4)}
    pids = {r[1] for r in results.values()}
    assert len(pids) == 2 and os.getpid() not in pids


@pytest.mark.slow
def test_a_dead_worker_names_the_trial_and_does_not_hang():
    jobs = [{"seed": s, "pause": 0.2, "die": 3} for s in range(6)]
    started = time.perf_counter()
    with pytest.raises(TrialCrashed, match="trial seed 3: its worker process was killed by SIGKILL"):
        list(run_jobs(square, jobs, workers=2))
    assert time.perf_counter() - started < 30
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("workers", [1, 2])
def test_a_trial_that_raises_is_named_with_its_error(workers):
    with pytest.raises(TrialCrashed, match=r"trial seed 1 raised(.|\n)*no square for 1"):
        list(run_jobs(square, [{"seed": s, "fail": 1} for s in range(3)], workers=workers))
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("workers", [1, 2])
def test_a_trial_that_raises_is_handed_to_on_error_and_the_rest_run(workers):
    jobs = [{"seed": s, "fail": 1} for s in range(3)]
    results = dict(run_jobs(square, jobs, workers=workers, on_error=lambda job, error: (job["seed"], error)))
    assert results[0][0] == 0 and results[2][0] == 4
    assert results[1][0] == 1 and "ValueError: no square for 1" in results[1][1]


def test_ctrl_c_stops_the_workers(tmp_path):
    """Ctrl-C once both workers are in their (minute-long) trials, not after a timer that a loaded machine's
    start-up of the workers outlasts."""
    sent = []

    def interrupt_when_both_run():
        end = time.monotonic() + 60.0
        while len(list(tmp_path.iterdir())) < 2 and time.monotonic() < end:
            time.sleep(0.01)
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)   # what Ctrl-C sends
    # as in a terminal: a shell starts a background job (a CI runner's, say) with SIGINT ignored, and Python
    # keeps that; then Ctrl-C cannot reach this process at all
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=interrupt_when_both_run, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            list(run_jobs(square, [{"seed": s, "pause": 60.0, "started": str(tmp_path)} for s in range(4)],
                          workers=2))
        stopped = time.perf_counter()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert stopped - sent[0] < 15   # the minute-long trials were stopped, not waited for
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0", "1"]   # in the first two trials
    assert not multiprocessing.active_children()


def test_a_sweep_is_every_combination():
    combos = parse_sweeps(["pick_method=dmp,gmm", "option:randomize=0,1,2"])
    assert len(combos) == 6 and {"pick_method": "gmm", "option:randomize": 2} in combos
    runs = settings([str(TREES / "pick_and_place.yaml")], {"object": "red_cube"}, combos)
    _, sweep, (doc, overrides, options) = runs[-1]
    assert overrides == {"object": "red_cube", "pick_method": "gmm"} and options == {"randomize": 2}
    assert parse_sweeps([]) == [{}]
    for bad in ("pick_method", "pick_method=", "=dmp"):
        with pytest.raises(UserError, match="expected KEY=V1,V2"):
            parse_sweeps([bad])
    with pytest.raises(UserError, match="given twice"):
        parse_sweeps(["a=1", "a=2"])


@pytest.mark.slow
def test_eval_sweeps_files_and_values_in_one_command(tmp_path, capsys):
    out = tmp_path / "sweep.json"
    tree = str(TREES / "pick_and_place.yaml")
    assert main(["eval", tree, "--trials", "1", "--seed", "0", "--sweep", "object=red_cube,basket",
                 "--json", str(out)]) == 0
    evaluations = json.loads(out.read_text())["evaluations"]
    assert [(e["file"], e["sweep"]) for e in evaluations] == [(tree, {"object": "red_cube"}), (tree, {"object": "basket"})]
    assert [e["tsr"] for e in evaluations] == [1.0, 0.0]   # the basket cannot be grasped
    assert "[object=basket]" in capsys.readouterr().out


def test_ray_runs_the_jobs_and_names_a_crash(monkeypatch):
    ray = pytest.importorskip("ray")
    # the local cluster's workers import this checkout (and this test module) like this process does
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(Path(__file__).parent), str(TREES.parent)]))
    ray.init(address="local", log_to_driver=False)   # run_jobs uses the cluster it finds and leaves it up
    try:
        results = dict(run_jobs(square, [{"seed": s} for s in range(3)], ray_address="local"))
        assert {i: r[0] for i, r in results.items()} == {0: 0, 1: 1, 2: 4}
        with pytest.raises(TrialCrashed, match="trial seed 2 failed on the Ray cluster"):
            list(run_jobs(square, [{"seed": s, "fail": 2} for s in range(3)], ray_address="local"))
        doc = read_tree(TREES / "pick_and_place.yaml")
        on_ray, here = (without_wall_times(evaluate(doc, 2, seed=0, overrides={"object": "glass"},
                                                    ray_address=address).as_dict()) for address in ("local", None))
        assert on_ray == here and on_ray["trials"] == 2
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_ctrl_c_stops_a_serial_evaluation_not_just_its_trial(monkeypatch):
    """SIGINT in the middle of the second trial (its tenth tick, not a timer that a fast machine outruns)
    ends the evaluation, not only that trial."""
    doc = read_tree(TREES / "pick_and_place.yaml")
    watched, tick = [], trials._Watch.tick

    def tick_and_interrupt(self, tree, count, now):
        if count == 1:
            watched.append(self)
        tick(self, tree, count, now)
        if len(watched) == 2 and count == 10:
            os.kill(os.getpid(), signal.SIGINT)
    monkeypatch.setattr(trials._Watch, "tick", tick_and_interrupt)
    with pytest.raises(KeyboardInterrupt):
        evaluate(doc, 3, seed=0, workers=1)
    assert len(watched) == 2   # the third trial never started
