"""Hyperparameters from the command line and from a skill's demos folder: each learner's are the keyword
arguments of its constructor (and the common `fit_dt`, `trim` of `Learner`), so a new one needs no CLI
change. `--param k=v` values are parsed to the type of the default (or of the annotation when the default
is None); a skill's `hyperparameters.yaml` beside its demonstrations sets its own per method; the
learner's constructor checks the ranges."""

from __future__ import annotations

import inspect
import math
import typing
from pathlib import Path

from bt_runtime.tree import yamlsource

from .base import Learner
from .errors import SkillError

TRUE, FALSE = {"true", "yes", "on", "1"}, {"false", "no", "off", "0"}


def hyperparameters(cls) -> dict[str, tuple[type, object]]:
    """{name: (value type, default)} of a learner class; the type of a tuple default is `tuple`."""
    out = {}
    for owner in (cls, Learner):
        hints = typing.get_type_hints(owner.__init__)
        for name, p in inspect.signature(owner.__init__).parameters.items():
            if p.kind is not p.KEYWORD_ONLY and p.kind is not p.POSITIONAL_OR_KEYWORD or name == "self":
                continue
            if p.default is not None:
                kind = tuple if isinstance(p.default, (tuple, list)) else type(p.default)
            else:
                kind = next(a for a in typing.get_args(hints[name]) if a is not type(None))
            out.setdefault(name, (kind, p.default))
    return out


def fits(kind: type, default, value) -> bool:
    """Whether `value` (read from a file) has a hyperparameter's type (`kind`, `default` from `hyperparameters`):
    a float any finite number, an int an integer, a tuple a list of its first item's type."""
    if value is None:
        return default is None
    if kind is tuple:
        return isinstance(value, list) and all(fits(type(default[0]), default[0], v) for v in value)
    if isinstance(value, bool) != (kind is bool):
        return False
    if kind is float:
        return isinstance(value, (int, float)) and math.isfinite(value)
    return isinstance(value, kind)


def parse_value(kind: type, default, text: str, where: str):
    """`text` as a value of `kind` (None for "none" when the default is None); SkillError naming `where`."""
    low = text.strip().lower()
    if default is None and low in ("none", "null"):
        return None
    item = type(default[0]) if kind is tuple else kind
    try:
        if kind is bool:
            if low not in TRUE | FALSE:
                raise ValueError
            return low in TRUE
        values = [item(part) for part in text.split(",") if part.strip()] if kind is tuple else [item(text)]
        if not values or any(isinstance(v, float) and not math.isfinite(v) for v in values):
            raise ValueError
        return values if kind is tuple else values[0]
    except ValueError:
        expected = {bool: "true or false", int: "an integer", float: "a finite number"}.get(item, item.__name__)
        if kind is tuple:
            expected = f"comma-separated values, each {expected}"
        raise SkillError(f"{where}: expected {expected}{' or none' if default is None else ''}, "
                         f"got {text!r}") from None


def parse_params(items: list[str], methods: dict[str, type], command: str) -> dict[str, dict[str, object]]:
    """`k=v` or `method.k=v` items for the learner classes `methods` ({method: class}):
    {method: {k: value}}. A plain `k` applies to every one of `methods` that has it."""
    chosen: dict[str, dict[str, object]] = {m: {} for m in methods}
    for item in items:
        where = f"{command}: --param {item}"
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise SkillError(f"{where}: expected NAME=VALUE (or METHOD.NAME=VALUE)")
        method, dot, name = key.strip().rpartition(".")
        targets = [method] if dot else list(methods)
        if dot and method not in methods:
            raise SkillError(f"{where}: unknown method {method!r} here (known: {', '.join(methods)})")
        known = {m: hyperparameters(methods[m]) for m in targets}
        having = [m for m in targets if name in known[m]]
        if not having:
            names = sorted(set().union(*known.values()))
            raise SkillError(f"{where}: {name!r} is not a hyperparameter of {' or '.join(targets)} "
                             f"(known: {', '.join(names)})")
        for m in having:
            kind, default = known[m][name]
            chosen[m][name] = parse_value(kind, default, text, where)
    return chosen


def check_types(method: str, known: dict[str, tuple[type, object]], values: dict, where: str) -> None:
    """SkillError naming `where` unless every value of `values` fits its hyperparameter in `known`."""
    for name, value in values.items():
        kind, default = known[name]
        if not fits(kind, default, value):
            expected = {bool: "true or false", int: "an integer", float: "a finite number", tuple: "a list"}.get(
                kind, kind.__name__)
            raise SkillError(f"{where}: {method} {name} must be {expected}"
                             f"{' or none' if default is None else ''}, got {value!r}")


SKILL_FILE = "hyperparameters.yaml"


def skill_hyperparameters(folder, methods: dict[str, type]) -> dict[str, dict[str, object]]:
    """What `folder`/hyperparameters.yaml (a skill's demos folder) sets for each of `methods`
    ({method: class}): {method: {name: value}}, empty without the file. The file is a mapping
    `method: {name: value}`; a malformed one, an unknown method or name, or a value out of range is a
    SkillError naming the file."""
    from . import METHODS

    chosen: dict[str, dict[str, object]] = {m: {} for m in methods}
    path = Path(folder) / SKILL_FILE
    if not path.exists():   # a FIFO or a device there is refused by the reader, not skipped
        return chosen
    doc, _, problems = yamlsource.load(path)
    if problems:
        raise SkillError(problems[0])
    if doc is None:
        return chosen
    if not isinstance(doc, dict) or not all(isinstance(v, dict) for v in doc.values()):
        raise SkillError(f"{path}: expected a mapping of method to {{hyperparameter: value}}")
    for method, values in doc.items():
        if method not in METHODS:
            raise SkillError(f"{path}: unknown method {method!r} (known: {', '.join(METHODS)})")
        known = hyperparameters(METHODS[method])
        unknown = [str(name) for name in values if name not in known]
        if unknown:
            raise SkillError(f"{path}: {unknown[0]!r} is not a hyperparameter of {method} "
                             f"(known: {', '.join(sorted(known))})")
        check_types(method, known, values, str(path))
        try:
            METHODS[method](**values)   # the constructor's range checks, here where the file can be named
        except SkillError as exc:
            raise SkillError(f"{path}: {exc}") from None
        if method in chosen:
            chosen[method] = dict(values)
    return chosen
