"""CLI plugin: `bt-runtime eval FILE --trials N --seed S [--randomize LEVEL|FILE] [--json FILE] [--set key=value]...`."""

from __future__ import annotations

import json
import sys

from bt_runtime.argtypes import parse_sets, positive_int, positive_number
from bt_runtime.errors import UserError
from bt_runtime.fileio import write_atomic
from bt_runtime.treefile import read_tree


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="task and subtask success rates of a tree over randomised MuJoCo scenes")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--trials", type=positive_int, default=10, metavar="N", help="scenes to run (default 10)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the first scene (trial i: S + i)")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a blackboard entry (repeatable)")
    p.add_argument("--rate", type=positive_number, default=50.0, metavar="HZ", help="tick rate (default 50)")
    p.add_argument("--time-limit", type=positive_number, default=600.0, metavar="S",
                   help="fail a trial after S seconds of simulated time (default 600)")
    p.add_argument("--randomize", metavar="LEVEL|FILE",
                   help="randomised cells: level 0, 1 or 2, or a scenario YAML file (drivers/sim/randomize.py)")
    p.set_defaults(func=eval_command)


def summary(report: dict) -> str:
    lines = [f"{report['task']}: TSR {report['tsr']:.2f} over {report['trials']} trials (seeds {report['seed']}.."
             f"{report['seed'] + report['trials'] - 1}), {report['wall_time_per_trial']:.1f} s wall and "
             f"{report['sim_time_per_trial']:.1f} s simulated per trial"]
    lines += [f"  {name:<8} SSR {rate:.2f}" for name, rate in report["ssr"].items() if rate is not None]
    for failure in report["failures"]:
        lines.append(f"  seed {failure['seed']}: " + "; ".join(failure["causes"]))
    return "\n".join(lines)


def eval_command(args) -> int:
    if args.trials < 1:
        raise UserError(f"--trials must be at least 1, got {args.trials}")
    from ..sim import randomize
    from .trials import evaluate, progress_bar

    try:
        randomize.spec(args.randomize)  # a bad level or scenario file fails before the first trial
    except randomize.ScenarioError as exc:
        raise UserError(str(exc)) from None
    doc = read_tree(args.file)
    report = evaluate(doc, args.trials, args.seed, parse_sets(args.set), progress=progress_bar(),
                      rate=args.rate, time_limit=args.time_limit,
                      options={"randomize": args.randomize}).as_dict()
    report["randomize"] = args.randomize
    print(summary(report))
    if args.json:
        write_atomic(args.json, json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0
