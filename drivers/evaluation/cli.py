"""CLI plugin: `bt-runtime eval FILE... --trials N --seed S [--workers N | --ray ADDRESS] [--sweep KEY=A,B]...
[--randomize LEVEL|FILE] [--json FILE] [--preset NAME] [--set key=value]...`.

Every FILE is evaluated under every combination of the `--sweep` values (a sweep of methods x tasks x
randomisation levels is one command); all trials of all of them are scheduled together.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import time

import yaml

from bt_runtime.cli.argtypes import add_tree_options, parse_sets, positive_int, positive_number
from bt_runtime.cli.presets import add_preset_argument, with_preset
from bt_runtime.core.blackboard import Overrides
from bt_runtime.tree.loader import check_entries
from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import UserError
from bt_runtime.util.fileio import check_block, write_atomic, write_block

from ..backend import add_scene_argument
from . import thesis

OPTION_PREFIX = "option:"  # a sweep key naming a backend option rather than a blackboard entry


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="task and subtask success rates of trees over randomised MuJoCo scenes")
    p.add_argument("files", nargs="+", metavar="FILE")
    add_tree_options(p)
    p.add_argument("--trials", type=positive_int, default=10, metavar="N", help="scenes to run (default 10)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the first scene (trial i: S + i)")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON")
    p.add_argument("--markdown", metavar="FILE",
                   help="write the results as a table (TSR, SSR, false successes, the trials apart, each failure's "
                        "cause) into FILE, between the markers of --table (appended when absent)")
    p.add_argument("--table", default="eval", metavar="NAME", help="the name of that table's markers (default eval)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a blackboard entry (repeatable)")
    add_preset_argument(p)
    p.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="evaluate every combination of these values (repeatable): KEY is a blackboard entry, "
                        f"or {OPTION_PREFIX}NAME a backend option; values as --set takes them")
    p.add_argument("--workers", type=positive_int, default=cores(), metavar="N",
                   help="run trials in N processes at once (default: the core count, %(default)s)")
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run the trials on the Ray cluster at ADDRESS ('auto': the one this machine is in, "
                        "'local': start one here); needs bt-runtime[ray]")
    p.add_argument("--rate", type=positive_number, default=50.0, metavar="HZ", help="tick rate (default 50)")
    p.add_argument("--time-limit", type=positive_number, default=600.0, metavar="S",
                   help="fail a trial after S seconds of simulated time (default 600)")
    p.add_argument("--randomize", metavar="LEVEL|FILE",
                   help="randomised cells: level 0, 1 or 2, or a scenario YAML file (drivers/sim/randomize.py)")
    add_scene_argument(p)
    p.set_defaults(func=eval_command)
    thesis.register(subparsers)


def parse_sweeps(items: list[str]) -> list[dict]:
    """The combinations of `--sweep KEY=V1,V2` values, each a dict key -> value ([{}] without sweeps)."""
    axes = []
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or key == OPTION_PREFIX or not values.strip():
            raise UserError(f"--sweep {item!r}: expected KEY=V1,V2,... (e.g. pick_method=dmp,gmm)")
        try:
            parsed = yaml.safe_load(f"[{values}]")
        except yaml.YAMLError:
            raise UserError(f"--sweep {item!r}: the values are not valid YAML") from None
        if any(key == k for k, _ in axes):
            raise UserError(f"--sweep {key}: given twice; list all its values in one --sweep")
        axes.append((key, parsed))
    return [dict(zip([k for k, _ in axes], combo, strict=True)) for combo in itertools.product(*[v for _, v in axes])]


def settings(files: list[str], sets: Overrides, sweeps: list[dict], base_options: dict | None = None,
             preset: str | None = None, include_dirs: list[str] = ()) -> list[tuple]:
    """(file, sweep, (doc, overrides, options)) for every file and sweep combination: each tree's row of
    `preset`, `sets` over it, the sweep's entries over those; a sweep's `option:` values override
    `base_options`. A key or value the tree refuses, or a predicate of its `expect:`, is refused here,
    before any trial."""
    from . import expectations

    out = []
    for file in files:
        doc = read_tree(file, include_dirs=include_dirs)
        if doc.expect is None:
            print(f"warning: {file} has no 'expect:' section; each trial is judged by its root's result alone",
                  file=sys.stderr)
        for sweep in sweeps:
            entries = {k: v for k, v in sweep.items() if not k.startswith(OPTION_PREFIX)}
            overrides = with_preset(preset, doc.name, sets).merged(entries, {k: f"--sweep {k}" for k in entries})
            check_entries(doc, overrides)
            expectations.check(doc.expect, {**doc.blackboard, **overrides})   # a bad one: exit 2, no trial run
            options = {**(base_options or {}),
                       **{k[len(OPTION_PREFIX):]: v for k, v in sweep.items() if k.startswith(OPTION_PREFIX)}}
            out.append((file, sweep, (doc, overrides, options)))
    return out


def summary(report: dict) -> str:
    label = " ".join(f"{k}={v}" for k, v in report.get("sweep", {}).items())
    blocked = report["blocked_by_person"]
    tsr = "n/a" if report["tsr"] is None else f"{report['tsr']:.2f}"
    lines = [f"{report['task']}{f' [{label}]' if label else ''}: TSR {tsr} over {report['trials'] - blocked} "
             f"trials (seeds {report['seed']}..{report['seed'] + report['trials'] - 1}"
             f"{f'; {blocked} more the person refused wholly, apart: {blocked_seeds(report)}' if blocked else ''}), "
             f"{report['wall_time_per_trial']:.1f} s wall and {report['sim_time_per_trial']:.1f} s simulated per trial"]
    lines += [f"  {name:<8} SSR {rate:.2f}  ({report['methods'][name]}; checks held {report['check_rate'][name]:.2f})"
              for name, rate in report["ssr"].items() if rate is not None and report["check_rate"][name] is not None]
    lines.append(f"  false successes (tree SUCCESS, judged failed): {report['false_successes']}")
    for failure in report["failures"]:
        person = f"apart: {failure['person']}; " if failure.get("person") else ""
        lines.append(f"  seed {failure['seed']}: {person}" + "; ".join(failure["causes"]))
    return "\n".join(lines)


def blocked_seeds(report: dict) -> str:
    return ", ".join(map(str, report["blocked_by_person_seeds"]))


def check_randomize(spec: str | None) -> None:
    """A bad `--randomize` level or scenario file: UserError, before the first trial."""
    from ..sim import randomize

    try:
        randomize.spec(spec)
    except randomize.ScenarioError as exc:
        raise UserError(str(exc)) from None


def check_scene(name: str | None) -> None:
    """A `--scene` that names no scene file: UserError, before the first trial."""
    from ..sim.cell import scene_path

    try:
        scene_path(name)
    except FileNotFoundError as exc:
        raise UserError(f"--scene: {exc}") from None


def eval_command(args) -> int:
    from .trials import evaluate_all, progress_bar

    check_randomize(args.randomize)
    check_scene(args.scene)
    if args.markdown:   # a document the table cannot go into is refused before the trials, not after
        check_block(args.markdown, *(m.format(name=args.table) for m in MARKERS))
    runs = settings(args.files, parse_sets(args.set), parse_sweeps(args.sweep), {"randomize": args.randomize, "scene": args.scene},
                    args.preset, args.include_dir)
    started = time.perf_counter()
    reports = evaluate_all([run for _, _, run in runs], args.trials, args.seed, progress=progress_bar(),
                           workers=args.workers, ray_address=args.ray, rate=args.rate, time_limit=args.time_limit)
    out = [{**report.as_dict(), "randomize": options.get("randomize"),
            **({"file": file, "sweep": sweep} if len(runs) > 1 else {})}
           for (file, sweep, (_, _, options)), report in zip(runs, reports, strict=True)]
    print("\n".join(summary(r) for r in out))
    n, elapsed = args.trials * len(runs), time.perf_counter() - started
    where = f"on Ray at {args.ray}" if args.ray else f"{min(args.workers, n)} at a time"
    print(f"{n} trials in {elapsed:.1f} s wall, {elapsed / n:.1f} s per trial ({where})", file=sys.stderr)
    if args.json:
        write_atomic(args.json, json.dumps(out[0] if len(out) == 1 else {"evaluations": out}, indent=2) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    if args.markdown:
        write_block(args.markdown, *(m.format(name=args.table) for m in MARKERS), markdown_table(out),
                    args.command_line)
        print(f"wrote the {args.table} table into {args.markdown}", file=sys.stderr)
    return 0


MARKERS = ("<!-- eval {name}: begin (generated by bt-runtime eval --markdown: do not edit) -->",
           "<!-- eval {name}: end -->")
CAUSE_CHARS = 160   # a failure's first cause, as long as a table cell stays readable


def markdown_table(reports: list[dict]) -> str:
    """One row per evaluated setting: TSR, SSR per subtask, false successes, the trials counted apart, and
    each failed trial's seed with its first cause."""
    subtasks = sorted({name for r in reports for name in r["ssr"]})
    head = ["task", "randomize", "trials", "TSR", *(f"SSR {s}" for s in subtasks), "false successes",
            "apart (the person)", "failures"]
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in reports:
        label = r["task"] + "".join(f" {k}={v}" for k, v in r.get("sweep", {}).items())
        failures = "; ".join(f"{f['seed']}: {_cell(f['causes'][0] if f['causes'] else f['tree'])}"
                             for f in r["failures"] if not f.get("person")) or "-"
        cells = [label, str(r.get("randomize") or 0), str(r["trials"]), _rate(r["tsr"]),
                 *(_rate(r["ssr"].get(s)) for s in subtasks), str(r["false_successes"]),
                 ", ".join(map(str, r["blocked_by_person_seeds"])) or "-", failures]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _rate(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def _cell(text: str) -> str:
    text = " ".join(str(text).replace("|", "/").split())
    return text if len(text) <= CAUSE_CHARS else text[:CAUSE_CHARS - 1] + "…"
