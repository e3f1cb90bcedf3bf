"""Task evaluation in MuJoCo: trials of a tree on seeded scenes (`trials`), judged from the simulator's
ground truth by the tree's `expect:` section (`judges`, `predicates`), and the `eval` command (`cli`)."""

from .judges import Judge, Verdict
from .predicates import PREDICATES, Predicate
from .trials import Report, TrialResult, evaluate, progress_bar, run_trial

__all__ = ["PREDICATES", "Judge", "Predicate", "Report", "TrialResult", "Verdict", "evaluate", "progress_bar",
           "run_trial"]
