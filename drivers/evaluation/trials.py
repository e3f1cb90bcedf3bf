"""Task evaluation in MuJoCo: run a tree on N randomised scenes, judge each run from the simulator's
ground truth by the tree's `expect:` section (`judges`), and report the task success rate (TSR), per-subtask success rates (SSR) and the
causes of failure.

A trial that raises, or whose simulation goes unstable (MuJoCo's bad-value warnings), is a failed trial
with that cause, and the evaluation goes on. Trial i uses the scene seed `seed + i`; everything (layout, physics, learners, the simulated person) is
seeded, so a seed repeats exactly.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from py_trees.common import Status

from bt_runtime.core.backend import arrange_cell, make_backend
from bt_runtime.core.blackboard import Overrides
from bt_runtime.core.context import Context
from bt_runtime.hri import channel as hri
from bt_runtime.nodes.base import GUARDED_ERRORS
from bt_runtime.run.runner import Runner, tree_failure
from bt_runtime.tree.loader import build_tree

from .judges import Judge
from .workers import run_jobs

# MuJoCo's warnings that it found the simulation unstable (and reset the data: the world is broken)
UNSTABLE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


def instability(cell) -> str | None:
    """Why the simulation of `cell` is not to be judged (MuJoCo found a NaN, Inf or huge value in a
    position, velocity or acceleration since the reset), naming the body of the degree of freedom; or None."""
    model, data = cell.model, cell.data
    for kind in UNSTABLE:
        stat = data.warning[kind]
        if stat.number:
            what = kind.name.removeprefix("mjWARN_BAD")
            dof = int(stat.lastinfo)
            body = model.body(model.dof_bodyid[dof]).name if 0 <= dof < model.nv else "?"
            return (f"the simulation went unstable (MuJoCo: NaN, Inf or huge value in {what} at DOF {dof}, "
                    f"body {body}); the world was reset by MuJoCo and is not judged")
    return None


def subtask_of(skill: str) -> str:
    """The subtask a learned skill serves: its name's first word (pick_side_glass: pick)."""
    return skill.split("_", 1)[0]


class _Watch:
    """Runner observer feeding the judge every tick, and noting the method of every learned-skill leaf
    (a node with `skill` and `method` parameters) that ran; stops the run when the simulation goes unstable."""

    def __init__(self, judge: Judge, cell):
        self.judge, self.cell = judge, cell
        self.runner: Runner | None = None
        self.unstable: str | None = None
        self.learned: list = []
        self.methods: dict[str, set[str]] = {}   # skill -> the methods it ran with

    def start(self, tree, context):
        self.learned = [n for n in tree.root.iterate()
                        if hasattr(n, "args") and {"skill", "method"} <= set(n.args.spec.params)]

    def tick(self, tree, tick_count, now):
        self.unstable = self.unstable or instability(self.cell)
        if self.unstable:
            self.runner.request_stop()
            return
        running = set()
        for node in self.learned:
            if node.status == Status.RUNNING:
                try:
                    skill = str(node.p("skill"))
                    self.methods.setdefault(skill, set()).add(str(node.p("method")))
                    running.add(skill)
                except GUARDED_ERRORS:   # a reference the node itself will fail on
                    pass
        self.judge.tick(now, frozenset(running))

    def stop(self, tree, status):
        pass


@dataclass
class TrialResult:
    seed: int
    success: bool
    subtasks: dict[str, list[bool]]
    causes: list[str]
    tree_status: str
    sim_time: float
    wall_time: float
    methods: dict[str, list[str]] = field(default_factory=dict)   # learned skill -> the methods it ran with
    # a failed trial in which the person helped with none of the requests they were asked (how many, and
    # how they ended): not the robot's failure, reported apart from TSR; "" otherwise
    person: str = ""


def run_trial(doc, seed: int, overrides: dict, rate: float = 50.0, time_limit: float = 600.0,
              options: dict | None = None) -> TrialResult:
    """One run of a checked tree on the scene of `seed`, judged; `options` go to the backend and its
    service providers (e.g. {"human": "silent"} for a simulated person who never answers)."""
    started = time.perf_counter()
    backend = make_backend("sim", {"seed": seed, "headless": True, "tree": doc.name, **(options or {})})
    try:
        arrange_cell(backend, doc.setup, str(doc.path))   # the sim backend arranges it: no notice
        context = Context(clock=backend.clock, services=backend.services, seed=seed, tick_hooks=backend.tick_hooks)
        tree = build_tree(doc, overrides, context)
        board = {**doc.blackboard, **overrides}
        cell = backend.services["sim"]
        answered = _Answers(backend.services.get("hri"))
        judge = Judge(cell, doc.expect, board, backend.services)
        watch = _Watch(judge, cell)
        watch.runner = Runner(tree, rate=rate, time_limit=time_limit, observers=[watch])
        result = watch.runner.run()
        if watch.unstable:
            return TrialResult(seed, False, {}, [watch.unstable], "UNSTABLE", result.time,
                               time.perf_counter() - started)
        if result.reason == "interrupted":   # Ctrl-C (SIGINT) or SIGTERM: the evaluation stops, not this trial
            raise KeyboardInterrupt
        ok = result.status == Status.SUCCESS
        verdict = judge.verdict(ok)
        # plain bools: a judge's checks are numpy comparisons, which json cannot write
        subtasks = {name: [bool(o) for o in outcomes] for name, outcomes in verdict.subtasks.items()}
        success = ok and all(all(v) for v in subtasks.values())
        causes = list(verdict.causes)
        if not ok:
            causes.insert(0, f"tree {result.reason}: {tree_failure(tree.root)}")
        return TrialResult(seed, success, subtasks, causes, result.status.name, result.time,
                           time.perf_counter() - started, {k: sorted(v) for k, v in watch.methods.items()},
                           "" if success else answered.no_help())
    finally:
        backend.close()


class _Answers:
    """How the requests of a trial's tree to the person ended (the HRI channel's, when it has one)."""

    def __init__(self, channel):
        self.ended: list[str] = []
        if channel is not None:
            channel.add_listener(lambda req: None if req.pending else self.ended.append(req.state))

    def no_help(self) -> str:
        """"" when there were no requests or the person confirmed one; else how many, and how they ended."""
        asked = [s for s in self.ended if s != hri.WITHDRAWN]   # a withdrawn one was not left to the person
        if not asked or hri.CONFIRMED in asked:
            return ""
        counts = ", ".join(f"{asked.count(s)} {s}" for s in (hri.REFUSED, hri.EXPIRED) if s in asked)
        return f"the person helped with none of the {len(asked)} requests ({counts})"


@dataclass
class Report:
    task: str
    seed: int
    trials: list[TrialResult] = field(default_factory=list)

    def as_dict(self) -> dict:
        """The report: TSR; per subtask its SSR as the thesis counts it (`ssr`: the fraction of trials in
        which every check of the subtask held; a trial that ended before it was judged counts as failed)
        and the fraction of its checks that held (`check_rate`, an `each` item counting once); the
        methods its learned skills ran with (`methods`, "scripted" where none ran, `skills` per skill). TSR
        and SSR count the trials the robot can be judged on: a failed one in which the person helped with
        none of the requests (`TrialResult.person`) is counted apart (`blocked_by_person`)."""
        blocked = [t.seed for t in self.trials if t.person]
        judged = [t for t in self.trials if not t.person]
        n = len(self.trials)
        names = sorted({k for t in self.trials for k in t.subtasks})
        ssr = {name: sum(all(t.subtasks.get(name) or [False]) for t in judged) / len(judged) if judged else None
               for name in names}
        checks = {name: [o for t in judged for o in t.subtasks.get(name, [])] for name in names}
        check_rate = {name: sum(c) / len(c) if c else None for name, c in checks.items()}
        skills = {}
        for t in self.trials:
            for skill, used in t.methods.items():
                skills.setdefault(skill, set()).update(used)
        methods = {name: "+".join(sorted(set().union(*[m for s, m in skills.items() if subtask_of(s) == name])))
                   or "scripted" for name in names}
        # a false success: the tree reported SUCCESS and the world (the judge) says the task failed
        false = [t.seed for t in self.trials if t.tree_status == "SUCCESS" and not t.success]
        return {"task": self.task, "seed": self.seed, "trials": n,
                # TSR of the trials the robot can be judged on: those the person refused wholly are apart
                "tsr": sum(t.success for t in judged) / len(judged) if judged else None, "ssr": ssr,
                "blocked_by_person": len(blocked), "blocked_by_person_seeds": blocked,
                "check_rate": check_rate, "methods": methods, "skills": {k: sorted(v) for k, v in skills.items()},
                "false_successes": len(false), "false_success_seeds": false,
                "failures": [{"seed": t.seed, "tree": t.tree_status, "causes": t.causes, "person": t.person}
                             for t in self.trials if not t.success],
                "sim_time_per_trial": float(np.mean([t.sim_time for t in self.trials])) if n else None,
                "wall_time_per_trial": float(np.mean([t.wall_time for t in self.trials])) if n else None,
                "results": [{"seed": t.seed, "success": t.success, "subtasks": t.subtasks, "methods": t.methods}
                            for t in self.trials]}


def crashed(job: dict, error: str) -> TrialResult:
    """A trial that raised: failed, its cause the error's last line and where it was raised."""
    lines = [line.strip() for line in error.splitlines() if line.strip()]
    where = next((line for line in reversed(lines) if line.startswith("File ")), "")
    return TrialResult(job["seed"], False, {}, [f"trial raised {lines[-1] if lines else 'an error'}"
                                                + (f" ({where})" if where else "")], "ERROR", 0.0, 0.0)


def evaluate_all(settings: list[tuple], trials: int, seed: int = 0, progress=None, workers: int = 1,
                 ray_address: str | None = None, **run) -> list[Report]:
    """Evaluate each setting `(doc, overrides, options)` (a checked tree, its blackboard overrides, its
    backend options) over `trials` trials, seeds seed .. seed + trials - 1: every trial of every setting
    in one schedule, serially, in `workers` processes, or on the Ray cluster at `ray_address`
    (`workers.run_jobs`); the reports are the same wherever the trials ran. `progress(i, n, trial)` as
    trials finish; `run` is rate and time_limit."""
    jobs = [{"doc": doc, "seed": seed + i, "overrides": Overrides(overrides or {}), "options": dict(options or {}),
             **run} for doc, overrides, options in settings for i in range(trials)]
    results: list[TrialResult | None] = [None] * len(jobs)
    for done, (index, result) in enumerate(run_jobs(run_trial, jobs, workers, ray_address, crashed), 1):
        results[index] = result
        if progress:
            progress(done, len(jobs), result)
    return [Report(doc.name, seed, results[k * trials:(k + 1) * trials]) for k, (doc, _, _) in enumerate(settings)]


def evaluate(doc, trials: int, seed: int = 0, overrides: dict | None = None, progress=None,
             options: dict | None = None, **schedule) -> Report:
    """Run `trials` trials of a checked tree (seeds seed .. seed + trials - 1); `progress(i, n, trial)`;
    `schedule` is evaluate_all's workers, ray_address, rate and time_limit."""
    return evaluate_all([(doc, overrides, options)], trials, seed, progress, **schedule)[0]


def progress_bar(stream=sys.stderr):
    """A progress callback drawing `task [####  ] i/n, successes` on one line of `stream`."""
    succeeded = 0

    def draw(i: int, n: int, trial: TrialResult):
        nonlocal succeeded
        succeeded += trial.success
        filled = int(30 * i / n)
        stream.write(f"\r[{'#' * filled}{' ' * (30 - filled)}] {i}/{n} trials, {succeeded} succeeded, "
                     f"last {trial.wall_time:.1f} s")
        if i == n:
            stream.write("\n")
        stream.flush()
    return draw
