"""Presets: named sets of blackboard entries with one row per task tree (`--preset NAME|FILE`).

A preset file is YAML: `description:` (text) and `tasks:`, a mapping of tree names (a tree file's
`name:`) to the entries that tree gets, e.g. the thesis' learning method of each subtask of each task
(data/presets/thesis.yaml). A row's keys are the tree's own: a key the tree lacks is an error, as
`--set` of one is, and a tree the preset has no row for is an error naming the rows it has. `--set`
entries go over the preset's. A NAME is the file `data/presets/<name>.yaml` of the current folder when it
has one, else of the project's checkout.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..core.blackboard import Overrides
from ..tree import yamlsource
from ..util.errors import UserError

PROJECT_ROOT = Path(__file__).resolve().parent.parent.parent


def add_preset_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", metavar="NAME|FILE",
                        help="blackboard entries for this task tree from a preset (e.g. 'thesis': the thesis' "
                             "learning methods per task, data/presets/thesis.yaml); --set goes over it")


def preset_path(spec: str) -> Path:
    """The file a `--preset` names: a path as given, or data/presets/<name>.yaml (see the module docstring)."""
    if "/" in spec or spec.endswith((".yaml", ".yml")):
        return Path(spec)
    local = Path.cwd() / "data" / "presets" / f"{spec}.yaml"
    return local if local.is_file() else PROJECT_ROOT / "data" / "presets" / f"{spec}.yaml"


def read_preset(spec: str) -> dict[str, dict[str, Any]]:
    """The rows (tree name -> entries) of the preset `spec`; UserError naming the file when it is not one."""
    path = preset_path(spec)
    if not path.is_file():
        known = sorted(p.stem for p in (PROJECT_ROOT / "data" / "presets").glob("*.yaml"))
        raise UserError(f"--preset {spec}: no preset file {path} (presets here: {', '.join(known) or 'none'})")
    data, _, problems = yamlsource.load(str(path))
    if problems:
        raise UserError(f"--preset {spec}: " + "; ".join(problems))
    rows = data.get("tasks") if isinstance(data, dict) else None
    if not isinstance(rows, dict) or not all(isinstance(row, dict) and all(isinstance(k, str) for k in row)
                                             for row in rows.values()):
        raise UserError(f"--preset {spec}: {path} must hold 'tasks:', a mapping of tree names to mappings of "
                        "blackboard keys to values")
    return rows


def with_preset(spec: str | None, tree_name: str, sets: Overrides | dict[str, Any]) -> Overrides:
    """`sets` (the `--set` entries) over the row of preset `spec` for the tree named `tree_name`."""
    sets = Overrides(sets)
    if not spec:
        return sets
    rows = read_preset(spec)
    if tree_name not in rows:
        raise UserError(f"--preset {spec}: no row for tree '{tree_name}' (rows: {', '.join(rows) or 'none'})")
    row = rows[tree_name]
    base = Overrides(row, dict.fromkeys(row, f"--preset {spec} ({tree_name})"))
    return Overrides(base.merged(dict(sets), sets.origins), optional=sets.optional)
