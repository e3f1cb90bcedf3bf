"""The success predicates a tree's `expect:` section may use: their names, arguments and docs (`SPECS`), and
the check of an expectation's arguments against them (`arguments`, `check`), without MuJoCo: `validate`
runs it (entry point `bt_runtime.expectations`), `eval` before its first trial. The predicates themselves,
judged on the simulated cell, are `predicates`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bt_runtime.core.blackboard import Blackboard, MissingEntry, Scope, compile_value
from bt_runtime.core.registry import did_you_mean
from bt_runtime.util.errors import UserError

from ..sim.names import BOTTLES, CAPS, HOLES, LIQUID_CONTAINERS, OBJECTS, PEGS, VARIANT_OBJECTS

QUANTITY_TOLERANCE = 0.15
UPRIGHT_DEG = 10.0
NEAR = 0.03              # m: `near`'s default reach (horizontal)
INSERTED_DEPTH = 0.025   # m: `inserted`'s default: how far below the hole's mouth the peg's bottom must be
INSERTED_OFF = 0.002     # m: ... and how far (horizontally) its axis may be from the hole's
SHAKE_TIME = 0.5         # s of shaking that count as a shake
SHAKE_TOLERANCE = 0.10   # a shake `like` a skill: its frequency and amplitude within 10 % of the demos'
TARGETS = ("tray", "basket")


@dataclass(frozen=True)
class Arg:
    """An argument of a predicate: `kind` is one of object, target, bottle, container, liquid (a glass),
    number, boolean, skill (a skill name, "" for none), place (an object or `start`); `default` None means
    required."""

    kind: str    # also peg, hole (scene_insert.xml's)
    default: Any = None


@dataclass(frozen=True)
class Spec:
    """A predicate's arguments and what it holds for (the docs' words)."""

    args: dict[str, Arg]
    doc: str


CHOICES = {"object": (*OBJECTS, *VARIANT_OBJECTS), "target": TARGETS, "bottle": BOTTLES, "container": tuple(CAPS),
           "liquid": LIQUID_CONTAINERS, "place": ("start", *OBJECTS, *VARIANT_OBJECTS), "peg": PEGS, "hole": HOLES}

SPECS = {
    "held": Spec({"object": Arg("object")}, "the gripper held `object` at some time during the run"),
    "placed": Spec({"object": Arg("object"), "target": Arg("target")},
                   "`object` rests on or in `target` (tray, basket) and the gripper let go of it"),
    "near": Spec({"object": Arg("object"), "of": Arg("place", "start"), "within": Arg("number", NEAR)},
                 "`object` rests let go within `within` m (horizontally) of `of`: where it stood when the run "
                 "began (`start`: put back where it was) or another object"),
    "upright": Spec({"object": Arg("object"), "on_table": Arg("boolean", True), "degrees": Arg("number", UPRIGHT_DEG)},
                    "`object` stands within `degrees` of upright (a cube: on any of its faces), let go, and "
                    "(`on_table`) on the table"),
    "on_top_of": Spec({"object": Arg("object"), "support": Arg("object")},
                      "`object` rests on `support` (any object: a cube on a cube, the tray, a basket's floor), let "
                      "go: they touch, and the contact is under `object` with its normal within 45 deg of vertical"),
    "inside": Spec({"object": Arg("object"), "container": Arg("object")},
                   "`object`'s centre lies within `container`'s collision geometry's box (its own frame, walls "
                   "and floor included: a basket, a glass), let go"),
    "inserted": Spec({"object": Arg("peg"), "into": Arg("hole"), "depth": Arg("number", INSERTED_DEPTH),
                      "off": Arg("number", INSERTED_OFF)},
                     "the peg `object` is down in the hole of `into`, let go: its bottom at least `depth` m below "
                     "the hole's mouth, its axis within `off` m of the hole's and within 3 deg of it"),
    "poured": Spec({"bottle": Arg("bottle"), "quantity": Arg("number"), "tolerance": Arg("number", QUANTITY_TOLERANCE)},
                   "what left `bottle` is `quantity` mL within `tolerance` (a fraction of it)"),
    "contains": Spec({"container": Arg("liquid", "glass"), "quantity": Arg("number"),
                      "tolerance": Arg("number", QUANTITY_TOLERANCE)},
                     "the glass holds `quantity` mL within `tolerance` (a fraction of it)"),
    "not_spilled": Spec({"max": Arg("number", 0)}, "at most `max` mL fell outside the glass"),
    "capped": Spec({"container": Arg("container")}, "`container`'s cap (the glass's lid) is on at the end"),
    "shaken": Spec({"object": Arg("object", "glass"), "seconds": Arg("number", SHAKE_TIME),
                    "capped": Arg("boolean", True), "like": Arg("skill", ""),
                    "tolerance": Arg("number", SHAKE_TOLERANCE)},
                   "the held `object` oscillated (off its moving average by more than 2 mm) for at least "
                   "`seconds` in one shake, (`capped`) capped all the while, and (`like`: a skill) at the "
                   "frequency and amplitude of that skill's demonstrations, each within `tolerance` (a "
                   "fraction) of their mean"),
    "with_person": Spec({"object": Arg("object")},
                        "`object` was handed over: the person took it from the gripper and it stands in their "
                        "corner"),
}


def _resolve(value: Any, board: dict[str, Any]) -> Any:
    return compile_value(value).get(Scope(Blackboard(board)))


def _checked(name: str, arg: str, kind: str, value: Any) -> Any:
    if kind in ("number", "boolean"):
        good = isinstance(value, bool) if kind == "boolean" else \
            isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0
        if not good:
            raise ValueError(f"'{arg}' must be {'true or false' if kind == 'boolean' else 'a number >= 0'}, "
                             f"got {value!r}")
        return float(value) if kind == "number" else value
    if kind == "skill":
        if not isinstance(value, str):
            raise ValueError(f"'{arg}' must be a skill name, got {value!r}")
        return value
    if value not in CHOICES[kind]:
        raise ValueError(f"'{arg}' must be one of {', '.join(CHOICES[kind])}, got {value!r}"
                         f"{did_you_mean(str(value), CHOICES[kind])}")
    return value


def arguments(expectation, board: dict[str, Any]) -> tuple[str, list[dict[str, Any]]]:
    """The predicate of one expectation and its checked arguments (one set per item of an `each`),
    resolved against `board`; UserError naming the file, line and predicate for an unknown name or a bad
    argument. Needs no cell: `eval` calls it through `check` before the first trial."""
    where = f"{expectation.mark}: expect.{expectation.subtask}: {expectation.predicate}"
    spec = SPECS.get(expectation.predicate)
    if spec is None:
        raise UserError(f"{expectation.mark}: expect.{expectation.subtask}: unknown predicate "
                        f"'{expectation.predicate}'{did_you_mean(expectation.predicate, SPECS)}; known: "
                        f"{', '.join(SPECS)}")
    for arg in expectation.args:
        if arg not in spec.args:
            raise UserError(f"{where}: unknown argument '{arg}'{did_you_mean(str(arg), spec.args)}; it takes "
                            f"{', '.join(spec.args) or 'none'}")
    boards = [board]
    try:
        if expectation.each is not None:
            items, name = expectation.each
            items = _resolve(items, board)
            if not isinstance(items, list):
                raise ValueError(f"each's items must be a list, got {items!r}")
            boards = [{**board, name: item} for item in items]
        sets = []
        for b in boards:
            values = {}
            for arg, wanted in spec.args.items():
                if arg not in expectation.args and wanted.default is None:
                    raise ValueError(f"missing argument '{arg}'")
                raw = _resolve(expectation.args[arg], b) if arg in expectation.args else wanted.default
                values[arg] = _checked(expectation.predicate, arg, wanted.kind, raw)
            sets.append(values)
        return expectation.predicate, sets
    except (ValueError, MissingEntry) as exc:
        raise UserError(f"{where}: {exc}") from None


def check(expectations, board: dict[str, Any]) -> None:
    """Refuse, before any trial, what `build` would refuse in each of them (UserError)."""
    for expectation in expectations or ():
        arguments(expectation, board)


def problems(doc) -> list[str]:
    """Every expectation of the tree `doc` that `check` refuses, as `FILE:LINE:COLUMN: message` lines (what
    `validate` reports)."""
    found = []
    for expectation in doc.expect or ():
        try:
            arguments(expectation, dict(doc.blackboard))
        except UserError as exc:
            found.append(str(exc))
    return found
