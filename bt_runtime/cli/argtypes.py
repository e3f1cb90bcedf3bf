"""argparse value types shared by the sub-commands (bad values end in argparse's usage error, exit 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import Any

import yaml

from ..core.blackboard import Overrides
from ..tree import yamlsource
from ..util.errors import UserError


def _finite(text: str, ok: Callable[[float], bool], expected: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"expected {expected}, got '{text}'")
    return value


def positive_number(text: str) -> float:
    """A finite number > 0 (rates, durations)."""
    return _finite(text, lambda v: v > 0, "a positive number")


def non_negative_number(text: str) -> float:
    """A finite number >= 0 (delays)."""
    return _finite(text, lambda v: v >= 0, "a number of at least 0")


def tick_rate(text: str) -> float:
    """A tick rate in Hz, 0.1 to 10 000: at 1e-300 Hz the first wait would never end, at 1e9 Hz a tick of
    runner time takes millions of ticks."""
    return _finite(text, lambda v: 0.1 <= v <= 10_000, "a rate from 0.1 to 10000 Hz")


def positive_int(text: str) -> int:
    """An integer >= 1 (counts)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got '{text}'")
    return value


def port_number(text: str) -> int:
    """A TCP port, 0 (any free port) to 65535."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number from 0 to 65535, got '{text}'")
    return value


def add_tree_options(parser: argparse.ArgumentParser) -> None:
    """The options of every command that reads a tree file: `--include-dir` (repeatable)."""
    parser.add_argument("--include-dir", action="append", default=[], metavar="DIR",
                        help="also allow includes from DIR (default: only the tree's own folder and below)")


# Spellings of an earlier release, accepted (not shown in --help) for one more: the CLI's words are in
# CONTRIBUTING.md ("The command line's words").
_ROBOT_ALIASES = {"sim": "--sim", "remote": "--remote"}


def add_robot_argument(parser: argparse.ArgumentParser, names: Sequence[str], default: str | None, help: str,
                       checked: bool = True) -> None:
    """`--robot NAME`, the one way a command is told which robot it drives (one of `names`; not `checked`:
    the command checks it), with the old flags (`--sim`, `--remote`) of the names that had one as hidden
    aliases."""
    parser.add_argument("--robot", choices=list(names) if checked else None, default=default, metavar="NAME",
                        help=f"{help}: {', '.join(names)}" + (" (default: %(default)s)" if default else ""))
    for name in names:
        if name in _ROBOT_ALIASES:
            parser.add_argument(_ROBOT_ALIASES[name], dest="robot", action="store_const", const=name,
                                help=argparse.SUPPRESS)


def parse_sets(items: list[str]) -> Overrides:
    """`--set key=value` pairs, values YAML scalars or flow collections (`n=3`, `xs=[1, 2]`), and
    `--set @FILE`: every entry of a YAML mapping file (entries a tree that lacks them ignores; a preset
    of rows per task is `--preset`'s, and refused here); later items override earlier ones. What the values must be
    is the tree's to say (`loader.check_entries`)."""
    out = Overrides()
    for item in items:
        if item.startswith("@"):
            entries = _set_file(item[1:])
            out = out.merged(entries, dict.fromkeys(entries, f"--set {item}"), optional=True)
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UserError(f"--set {item!r}: expected key=value or @FILE")
        out = out.merged({key: _value(item, value)}, {key: f"--set {key}"})
    return out


def _value(item: str, text: str) -> Any:
    if not text.strip():
        return ""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        raise UserError(f"--set {item!r}: the value is not valid YAML") from None
    except (ValueError, RecursionError):  # an integer of over 4300 digits; nesting deeper than Python's stack
        raise UserError(f"--set {item[:60]!r}...: the value is too large or too deeply nested") from None


def _set_file(path: str) -> dict[str, Any]:
    """A preset, read as a tree file is (a regular file of at most 2 MB, aliases bounded, no duplicate keys)."""
    data, _, problems = yamlsource.load(path)
    if problems:
        raise UserError(f"--set @{path}: " + "; ".join(problems))
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        raise UserError(f"--set @{path}: expected a mapping of blackboard keys to values")
    if isinstance(data.get("tasks"), dict):   # its rows would all be keys no tree has: ignored, silently
        raise UserError(f"--set @{path}: a preset with a row per task: give it as --preset {path}")
    return data
