"""Learning skills from demonstrations: demos, preprocessing, BC / DMP / GMM-GMR / rhythmic / replay
learners with one interface, model files and the thesis' metrics.

    demos = skills.load_demos("data/demos/pick")
    model = skills.DMP(n_basis=50).fit(demos)
    traj = model.generate(start=pose, goal=pose, duration=None, dt=0.01)
    model.save("models/pick_dmp.npz"); skills.load_model("models/pick_dmp.npz")
"""

from . import metrics
from .base import Learner
from .bc import BehaviorCloning
from .demos import POSE_COLUMNS, Demo, load_demos
from .dmp import DMP
from .errors import DemoError, ModelError, SkillError
from .gmm import GMMGMR
from .model_io import load_model, read_metadata
from .replay import Replay
from .rhythmic import RhythmicDMP
from .trajectory import Trajectory

METHODS = {cls.method: cls for cls in (DMP, GMMGMR, BehaviorCloning, RhythmicDMP, Replay)}

__all__ = ["BehaviorCloning", "DMP", "Demo", "DemoError", "GMMGMR", "Learner", "METHODS", "ModelError",
           "POSE_COLUMNS", "Replay", "RhythmicDMP", "SkillError", "Trajectory", "load_demos", "load_model",
           "metrics", "read_metadata"]
