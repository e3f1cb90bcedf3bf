"""Task evaluation in MuJoCo: trials of a tree on seeded scenes (`trials`), judged from the simulator's
ground truth (`judges`), and the `eval` command (`cli`)."""

from .judges import JUDGES, Judge, PickAndPlace, Verdict, judge_for
from .trials import Report, TrialResult, evaluate, progress_bar, run_trial

__all__ = ["JUDGES", "Judge", "PickAndPlace", "Report", "TrialResult", "Verdict", "evaluate", "judge_for",
           "progress_bar", "run_trial"]
