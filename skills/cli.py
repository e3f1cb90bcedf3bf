"""CLI plugin: `bt-runtime train` and `bt-runtime evaluate-skill`."""

from __future__ import annotations

import json
import math
import sys
from functools import partial
from pathlib import Path

from bt_runtime.fileio import write_atomic

from .demos import load_demos
from .errors import SkillError

# shorthand options: option name -> (constructor keyword, methods it applies to); `--param` reaches all
HYPERPARAMETERS = {
    "n_basis": ("n_basis", {"dmp"}), "alpha": ("alpha", {"dmp"}), "formulation": ("formulation", {"dmp"}),
    "n_components": ("n_components", {"gmm"}), "max_components": ("max_components", {"gmm"}),
    "task_parameterized": ("task_parameterized", {"gmm"}), "hidden": ("hidden", {"bc"}),
    "max_iter": ("max_iter", {"bc"}), "harmonics": ("harmonics", {"rhythmic"}),
    "cycles": ("cycles", {"rhythmic"}), "demo_index": ("demo_index", {"replay"}),
    "fit_dt": ("fit_dt", None), "no_trim": ("trim", None),
}
EVALUATED = (("BC", "bc"), ("DMP", "dmp"), ("GMM", "gmm"))


class ProgressBar:
    """A one-line progress bar on stderr, drawn only when stderr is a terminal."""

    def __init__(self, label: str):
        self.label, self.active = label, sys.stderr.isatty()

    def __call__(self, fraction: float, message: str) -> None:
        if self.active:
            filled = int(30 * fraction)
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{' ' * (30 - filled)}] {fraction:4.0%} {message[:40]:<40}")
            sys.stderr.flush()

    def close(self) -> None:
        if self.active:
            sys.stderr.write("\n")


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="learn a skill model from demonstrations")
    p.add_argument("skill", metavar="SKILL", help="skill name stored in the model (pick, place, pour, shake...)")
    p.add_argument("--method", required=True, choices=["dmp", "gmm", "bc", "rhythmic", "replay"])
    p.add_argument("--demos", required=True, metavar="DIR", help="a demo CSV or a folder of them")
    p.add_argument("--out", required=True, metavar="FILE", help="model file to write (.npz)")
    h = p.add_argument_group("hyperparameters (defaults: the learner's; docs/skills.md lists them all)")
    h.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="any hyperparameter of the method, e.g. alpha_s=3 or hidden=32,32 (repeatable)")
    h.add_argument("--n-basis", type=int, help="dmp: basis functions per dimension (50)")
    h.add_argument("--alpha", type=float, help="dmp: damping gain D (25; K = D^2/4)")
    h.add_argument("--formulation", choices=["pastor", "classic"], help="dmp: transformation system (pastor)")
    h.add_argument("--n-components", type=int, help="gmm: Gaussians (default: chosen by BIC)")
    h.add_argument("--max-components", type=int, help="gmm: largest K tried by BIC (10)")
    h.add_argument("--task-parameterized", action="store_true", default=None,
                   help="gmm: TP-GMM with start and goal frames (default: gamma rescaling)")
    h.add_argument("--hidden", type=int, nargs="+", help="bc: hidden layer sizes (64 64)")
    h.add_argument("--max-iter", type=int, help="bc: training epochs at most (200)")
    h.add_argument("--harmonics", type=int, help="rhythmic: Fourier harmonics (3)")
    h.add_argument("--cycles", type=float, help="rhythmic: cycles per execution (as demonstrated)")
    h.add_argument("--demo-index", type=int, help="replay: which demo (0)")
    h.add_argument("--fit-dt", type=float, help="resampling step of the demos in s (0.01)")
    h.add_argument("--no-trim", action="store_false", default=None, help="keep idle samples at start and end")
    p.set_defaults(func=train_command)

    e = subparsers.add_parser("evaluate-skill", help="leave-one-out table of BC, DMP and GMM on demos")
    e.add_argument("skill", metavar="SKILL")
    e.add_argument("--demos", required=True, metavar="DIR")
    e.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    e.add_argument("--plots", metavar="DIR", help="write PNG plots of demos against generated trajectories")
    e.add_argument("--param", action="append", default=[], metavar="[METHOD.]NAME=VALUE",
                   help="a hyperparameter for every evaluated method that has it, or for one "
                        "(bc., dmp., gmm.), e.g. fit_dt=0.02 or dmp.n_basis=30 (repeatable)")
    e.set_defaults(func=evaluate_command)


def _hyperparameters(args) -> dict:
    from . import METHODS
    from .params import parse_params

    chosen = parse_params(args.param, {args.method: METHODS[args.method]}, "train")[args.method]
    for option, (keyword, methods) in HYPERPARAMETERS.items():
        value = getattr(args, option)
        if value is None:
            continue
        flag = f"--{option.replace('_', '-')}"
        if methods is not None and args.method not in methods:
            raise SkillError(f"train: {flag} does not apply to --method {args.method}")
        if keyword in chosen:
            raise SkillError(f"train: {flag} and --param {keyword}=... both given; give one")
        chosen[keyword] = value
    return chosen


def train_command(args) -> int:
    from . import METHODS

    demos = load_demos(args.demos)
    model = METHODS[args.method](**_hyperparameters(args))
    bar = ProgressBar(f"train {args.skill}")
    try:
        model.fit(demos, progress=bar)
    finally:
        bar.close()
    model.save(args.out, skill=args.skill)
    print(f"{args.out}: {args.method} model of {args.skill} from {len(demos)} demo(s), "
          f"trained in {model.training_time:.3f} s")
    return 0


def format_table(rows: dict[str, dict[str, float]]) -> str:
    from .metrics import COLUMNS

    def cell(v: float) -> str:
        return "nan" if math.isnan(v) else f"{v:.4g}"

    lines = ["method " + " ".join(f"{c:>10}" for c in COLUMNS)]
    lines += [f"{name:<6} " + " ".join(f"{cell(row[c]):>10}" for c in COLUMNS) for name, row in rows.items()]
    return "\n".join(lines)


def evaluate_command(args) -> int:
    from . import METHODS
    from .evaluation import leave_one_out
    from .params import parse_params

    chosen = parse_params(args.param, {method: METHODS[method] for _, method in EVALUATED}, "evaluate-skill")
    # built once here, so that a value out of range fails before any training
    settings = {name: METHODS[method](**chosen[method]).hyperparameters for name, method in EVALUATED}
    demos = load_demos(args.demos)
    learners = {name: partial(METHODS[method], **chosen[method]) for name, method in EVALUATED}
    bar = ProgressBar(f"evaluate {args.skill}")
    try:
        rows, generated, references = leave_one_out(demos, learners, progress=bar)
    finally:
        bar.close()
    print(f"{args.skill}: leave-one-out over {len(demos)} demos "
          "(RMSE/EE/d_H in m and deg, J in m^2/s^5, t_train in s)")
    print(format_table(rows))
    for name, method in EVALUATED:
        if chosen[method]:
            print(f"{name} with " + ", ".join(f"{k}={v}" for k, v in chosen[method].items()))
    if args.json:
        _write_json(Path(args.json), {"skill": args.skill, "demos": [d.source for d in demos], "rows": rows,
                                      "hyperparameters": settings})
    if args.plots:
        from .plots import plot_method

        for name, _ in EVALUATED:
            for path in plot_method(args.skill, name, references, generated[name], Path(args.plots)):
                print(f"wrote {path}")
    return 0


def _write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(data, indent=2, allow_nan=True) + "\n")
