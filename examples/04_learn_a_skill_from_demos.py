"""Lesson 4: learn a skill from demonstrations and check its motion against the arm's limits.

`load_demos` reads the CSV files of one skill (here the scripted teacher's PICK demonstrations in
data/demos/pick; `bt-runtime record pick --out DIR` makes more). A learner (`DMP`, `GMMGMR`,
`BehaviorCloning`, `RhythmicDMP`, `Replay`: one interface) is fitted on them and generates a motion
to a new goal. Handed over with its nominal timing (`Fit`), a driver times it with `time_path` (slowed
down uniformly where it is too fast for the arm, its shape kept); `check_trajectory` refuses, before
anything moves, a motion that leaves the workspace or breaks a speed, acceleration or joint limit (with
`kinematics.ik`, sample by sample). The Skill node of a tree hands the robot its motions so, from the
"skills" service's cached models. Run it:
`python examples/04_learn_a_skill_from_demos.py`.
"""

from pathlib import Path

import numpy as np

import skills
from drivers import Limits, kinematics
from drivers.motion import Fit, TcpTrajectory, TrajectoryRefused, check_trajectory, time_path

DEMOS = Path(__file__).resolve().parents[1] / "data" / "demos" / "pick"

demos = skills.load_demos(DEMOS)
model = skills.DMP(n_basis=30).fit(demos)
default = model.generate(dt=0.01)               # from the demonstrations' mean start to their mean goal
goal = (default.position[-1] + [0.05, 0.03, 0.0], default.orientation[-1])  # 5 cm further, 3 cm aside
moved = model.generate(goal=goal, dt=0.01)
print(f"{len(demos)} demonstrations; the learnt motion lasts {moved.t[-1]:.2f} s and ends "
      f"{1000 * np.linalg.norm(moved.position[-1] - goal[0]):.1f} mm from the new goal")

limits = Limits()
nominal = TcpTrajectory(moved.t, moved.position, moved.orientation, fit=Fit())
path = time_path(nominal, limits, 0.01, q_start=kinematics.HOME)   # as a driver times it: slowed if too fast
try:
    joints = check_trajectory(path, limits, q_start=kinematics.HOME)   # IK of every sample too
    print(f"within the limits: {len(path.t)} samples, joint path {joints.shape}")
except TrajectoryRefused as exc:
    raise SystemExit(f"refused: {exc}") from None
