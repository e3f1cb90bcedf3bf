"""Learning skills from demonstrations: demos, preprocessing, BC / DMP / GMM-GMR / rhythmic / replay
learners with one interface, model files and the thesis' metrics.

    demos = skills.load_demos("data/demos/pick")
    model = skills.DMP(n_basis=50).fit(demos)
    traj = model.generate(start=pose, goal=pose, duration=None, dt=0.01)
    model.save("models/pick_dmp.npz"); skills.load_model("models/pick_dmp.npz")
"""

from . import metrics
from .bc import BehaviorCloning
from .demos import Demo, load_demos
from .dmp import DMP
from .gmm import GMMGMR
from .errors import DemoError, ModelError, SkillError
from .trajectory import Trajectory

__all__ = ["BehaviorCloning", "DMP", "GMMGMR", "Demo", "DemoError", "ModelError", "SkillError", "Trajectory", "load_demos", "metrics"]
