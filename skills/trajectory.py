"""`Trajectory`: what every learner's `generate` returns; `min_jerk`, the profile that shapes several."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .demos import Demo
from .errors import SkillError


def min_jerk(x: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10 x^3 - 15 x^4 + 6 x^5 of x clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


@dataclass(frozen=True)
class Trajectory:
    """Times `t` (M,) from 0 and samples `y` (M, D); pose trajectories have D = 8 like pose demos
    (x y z, qx qy qz qw, gripper) and also give `position`, `orientation` (xyzw) and `gripper`.
    `motion` is the time interval (begin, end) of the learned motion: all of `t` unless the trajectory
    was generated over the demos' recorded time base (`generate(span="recorded")`), when the start is held
    before it and the goal after it."""

    t: np.ndarray
    y: np.ndarray
    pose: bool = False
    motion: tuple[float, float] | None = None

    def _pose_only(self, what: str) -> None:
        if not self.pose:
            raise SkillError(f"Trajectory.{what}: this is a generic {self.y.shape[1]}-D trajectory, not a pose one")

    @property
    def position(self) -> np.ndarray:
        self._pose_only("position")
        return self.y[:, 0:3]

    @property
    def orientation(self) -> np.ndarray:
        self._pose_only("orientation")
        return self.y[:, 3:7]

    @property
    def rotations(self) -> Rotation:
        self._pose_only("rotations")
        return Rotation.from_quat(self.y[:, 3:7])

    @property
    def gripper(self) -> np.ndarray:
        self._pose_only("gripper")
        return self.y[:, 7]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return len(self.t)

    def as_demo(self) -> Demo:
        """The trajectory as a `Demo` (for metrics, plots, or as a demonstration itself)."""
        return Demo.from_arrays(self.t, self.y, pose=self.pose, source="<generated>")
