"""Leave-one-out evaluation of the learners on a set of demos: the thesis' Table 5.1."""

from __future__ import annotations

from collections.abc import Callable

from . import metrics
from .base import Learner
from .demos import Demo
from .errors import SkillError
from .preprocess import resample, trim_idle
from .trajectory import Trajectory


def leave_one_out(demos: list[Demo], learners: dict[str, Callable[[], Learner]],
                  progress: Callable[[float, str], None] | None = None, dt: float = 0.01,
                  compare: Callable[..., dict[str, float]] = metrics.compare):
    """For each held-out demo, fit every learner on the others and generate from the held-out demo's
    start to its goal over its duration; `compare(generated, reference, training_time=...)` gives each
    fold's row (`metrics.compare`, or `metrics.compare_rhythmic`). Returns ({name: mean row},
    {name: [generated Trajectory]}, held-out references (trimmed like the training demos))."""
    if len(demos) < 2:
        raise SkillError(f"evaluate: leave-one-out needs at least 2 demos, got {len(demos)}")
    progress = progress or (lambda fraction, message: None)
    rows = {name: [] for name in learners}
    generated: dict[str, list[Trajectory]] = {name: [] for name in learners}
    references = []
    total, done = len(demos) * len(learners), 0
    for i, held_out in enumerate(demos):
        rest = demos[:i] + demos[i + 1:]
        reference = resample(trim_idle(held_out), dt)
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
