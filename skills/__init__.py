"""Learning skills from demonstrations: demos, preprocessing, BC / DMP / GMM-GMR / rhythmic / replay
learners with one interface, model files and the thesis' metrics.

    demos = skills.load_demos("data/demos/pick")
    model = skills.DMP(n_basis=50).fit(demos)
    traj = model.generate(start=pose, goal=pose, duration=None, dt=0.01)
    model.save("models/pick_dmp.npz"); skills.load_model("models/pick_dmp.npz")

The names below load on first use (PEP 562), so `bt-runtime` starts without importing scikit-learn.
"""

from importlib import import_module

_SOURCES = {"Learner": "base", "BehaviorCloning": "bc", "POSE_COLUMNS": "demos", "Demo": "demos",
            "load_demos": "demos", "DMP": "dmp", "DemoError": "errors", "ModelError": "errors",
            "SkillError": "errors", "GMMGMR": "gmm", "load_model": "model_io", "read_metadata": "model_io",
            "Replay": "replay", "RhythmicDMP": "rhythmic", "Trajectory": "trajectory"}

# method name -> its learner's class: the one list of methods (the Skill node's choices, train, models)
_METHOD_CLASSES = {"dmp": "DMP", "gmm": "GMMGMR", "bc": "BehaviorCloning", "replay": "Replay",
                   "rhythmic": "RhythmicDMP"}
METHOD_NAMES = tuple(_METHOD_CLASSES)

__all__ = sorted([*_SOURCES, "METHODS", "METHOD_NAMES", "metrics"])


def __getattr__(name: str):
    if name in _SOURCES:
        value = getattr(import_module(f".{_SOURCES[name]}", __name__), name)
    elif name == "METHODS":
        value = {method: __getattr__(cls) for method, cls in _METHOD_CLASSES.items()}
    elif name == "metrics":
        value = import_module(".metrics", __name__)
    else:
        raise AttributeError(f"module 'skills' has no attribute {name!r}")
    globals()[name] = value  # cached: later look-ups skip __getattr__
    return value
