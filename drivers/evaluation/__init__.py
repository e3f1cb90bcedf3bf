"""Task evaluation in MuJoCo: trials of a tree on seeded scenes (`trials`, run in worker processes or on
Ray by `workers`), judged from the simulator's ground truth by the tree's `expect:` section (`judges`,
`predicates`), and the `eval` command (`cli`). The names below load their module on first use, so that
building the command line (which registers `eval`) imports neither MuJoCo nor OpenCV."""

from importlib import import_module

_HOMES = {"Judge": "judges", "Verdict": "judges", "PREDICATES": "predicates", "Predicate": "predicates",
          "Report": "trials", "TrialResult": "trials", "evaluate": "trials", "evaluate_all": "trials",
          "progress_bar": "trials", "run_trial": "trials"}
__all__ = sorted(_HOMES)


def __getattr__(name):
    if name in _HOMES:
        return getattr(import_module(f".{_HOMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
