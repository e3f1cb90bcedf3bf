"""Two protocols that score learners on a set of demos with the thesis' Table 5.1 metrics (`metrics`).

Each answers its own question, and both return ({name: mean row}, {name: [generated Trajectory, one per
demo]}, the reference demos (trimmed of idle samples and resampled, as the learners prepare theirs)):

- "retarget" (`leave_one_out`), the project's own: how well does a learner reproduce a demonstration it
  did not see, when it is sent to that demonstration's start and goal? Each demo is held out in turn,
  and every learner is fitted on the others and generated from the held-out demo's start to its goal
  over its duration. BC, DMP and GMM-GMR are all built to end on the goal they are given, so their EE
  is 0 by construction.
- "thesis" (`in_sample`): the thesis' Tables 5.2 to 5.4, as far as the thesis tells. It does not say how
  the demonstrations were split (Section 4.3 and Chapter 5 say nothing of holding any out), so every
  learner is fitted on all the demos and compared with each of them. Only the DMP is sent to each demo's
  start and goal: "we explored parametrization only for DMP" (Section 6.4), and only the DMP's EE is
  about 1e-7 m in the tables. GMM-GMR gives its regression over the phase, with neither start nor goal
  (Section 4.2.4, "Inference phase for GMM"; this GMR is anchored to the demos' mean start and goal).
  BC rolls its policy out from the demo's start (Section 4.2.4, "Inference phase for BC"); this
  project's BC policy is relative to a goal (skills/bc.py), so it is given none and heads for the demos'
  mean goal, the closest it has to the thesis' goal-free rollout. Every learner runs over its own
  duration (the demos' mean, times GMM's time factor), as the thesis' inference does.
"""

from __future__ import annotations

from collections.abc import Callable

from . import metrics
from .base import Learner
from .demos import Demo
from .errors import SkillError
from .preprocess import resample, trim_idle
from .trajectory import Trajectory

Learners = dict[str, Callable[[], Learner]]
Compare = Callable[..., dict[str, float]]
# the thesis protocol: the task parameters each method is generated with (Section 6.4: only the DMP's)
THESIS_TASK_PARAMETERS = {"dmp": ("start", "goal"), "bc": ("start",), "gmm": ()}


def _reference(demo: Demo, dt: float) -> Demo:
    return resample(trim_idle(demo), dt)


def _task_parameters(method: str, reference: Demo) -> dict:
    """The thesis protocol's `generate` keywords for `method` against `reference`."""
    given = {"start": reference.y[0], "goal": reference.y[-1]}
    return {p: given[p] for p in THESIS_TASK_PARAMETERS[method]}


def _no_progress(fraction: float, message: str) -> None:
    """The default progress callback: says nothing."""


def leave_one_out(demos: list[Demo], learners: Learners, progress: Callable[[float, str], None] | None = None,
                  dt: float = 0.01, compare: Compare = metrics.compare):
    """The "retarget" protocol: for each held-out demo, fit every learner on the others and generate from
    the held-out demo's start to its goal over its duration; `compare(generated, reference,
    training_time=...)` gives each fold's row (`metrics.compare`, or `metrics.compare_rhythmic`)."""
    if len(demos) < 2:
        raise SkillError(f"evaluate: leave-one-out needs at least 2 demos, got {len(demos)}")
    progress = progress or _no_progress
    rows = {name: [] for name in learners}
    generated: dict[str, list[Trajectory]] = {name: [] for name in learners}
    references = []
    total, done = len(demos) * len(learners), 0
    for i, held_out in enumerate(demos):
        rest = demos[:i] + demos[i + 1:]
        reference = _reference(held_out, dt)
        references.append(reference)
        start, goal = reference.y[0], reference.y[-1]
        for name, make in learners.items():
            model = make().fit(rest)
            traj = model.generate(start=start, goal=goal, duration=reference.duration, dt=dt)
            rows[name].append(compare(traj, reference, training_time=model.training_time))
            generated[name].append(traj)
            done += 1
            progress(done / total, f"{name} fold {i + 1}/{len(demos)}")
    return {name: metrics.mean_rows(r) for name, r in rows.items()}, generated, references


def in_sample(demos: list[Demo], learners: Learners, progress: Callable[[float, str], None] | None = None,
              dt: float = 0.01, compare: Compare = metrics.compare):
    """The "thesis" protocol: fit every learner once on all the demos, generate one trajectory per demo
    with the task parameters `THESIS_TASK_PARAMETERS` gives its method (the demo's start and goal, its
    start alone, or none) over the learner's own duration, and compare it with that demo."""
    progress = progress or _no_progress
    makers = {name: make() for name, make in learners.items()}
    others = sorted({m.method for m in makers.values()} - set(THESIS_TASK_PARAMETERS))
    if others:
        raise SkillError(f"evaluate: the thesis protocol is defined for {', '.join(THESIS_TASK_PARAMETERS)} "
                         f"only, not {', '.join(others)}")
    references = [_reference(d, dt) for d in demos]
    rows, generated = {}, {}
    for k, (name, model) in enumerate(makers.items()):
        model.fit(demos)
        generated[name] = [model.generate(dt=dt, **_task_parameters(model.method, ref)) for ref in references]
        rows[name] = metrics.mean_rows([compare(traj, ref, training_time=model.training_time)
                                        for traj, ref in zip(generated[name], references, strict=True)])
        progress((k + 1) / len(makers), f"{name} fitted on {len(demos)} demos")
    return rows, generated, references


PROTOCOLS = {"retarget": leave_one_out, "thesis": in_sample}
