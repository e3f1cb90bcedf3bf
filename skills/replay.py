"""Replay: one demonstration as it was recorded (the baseline); start and goal are ignored."""

from __future__ import annotations

import numpy as np

from .base import Endpoint, Episode, Learner, Progress
from .demos import Demo
from .errors import SkillError


class Replay(Learner):
    """Replays demo number `demo_index` (after the common trimming and resampling), stretched to
    `duration` if one is given."""

    method = "replay"

    def __init__(self, demo_index: int = 0, **common):
        super().__init__(demo_index=int(demo_index), **common)

    def fit(self, demos, progress: Progress | None = None):
        demos = [demos] if isinstance(demos, Demo) else list(demos)
        index = self.hyperparameters["demo_index"]
        if not -len(demos) <= index < len(demos):
            raise SkillError(f"replay: demo_index {index} but there are {len(demos)} demos")
        super().fit([demos[index]], progress)
        # trained on the whole set as far as the library is concerned (it picks one): else its cache,
        # keyed by every demonstration's hash, never matched and retrained the replay in every run
        self.demo_hashes, self.demo_sources = [d.sha256 for d in demos], [d.source for d in demos]
        return self

    def generate(self, start=None, goal=None, duration=None, dt=0.01, span="motion"):
        """The recorded trajectory; `start` and `goal` are accepted and ignored."""
        return super().generate(None, None, duration, dt, span)

    def _fit(self, episodes: list[Episode], progress: Progress) -> None:
        self.times, self.features = episodes[0].t, episodes[0].f
        progress(1.0, "replay stored")

    def _generate(self, start: Endpoint, goal: Endpoint, duration: float | None, dt: float):
        total = self.times[-1] if duration is None else float(duration)
        t = np.linspace(0.0, total, int(round(total / dt)) + 1)
        source = t * self.times[-1] / total
        return t, np.stack([np.interp(source, self.times, col) for col in self.features.T], axis=1)

    def _state(self) -> dict[str, np.ndarray]:
        return {"times": self.times, "features": self.features}

    def _load_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.times, self.features = arrays["times"], arrays["features"]
