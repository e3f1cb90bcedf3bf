"""Which bt_runtime node types are BehaviorTree.CPP 4 built-ins, and under which tag and port names.

A `Builtin` says: our type `ours` with the parameter values `fixed` is BT.CPP's `<tag>` with the
attributes `constants`; our parameters `ports` are its ports of other names, multiplied by `scale`
(seconds to milliseconds). The other core and robot node types are custom BT.CPP nodes of the same
name and parameters, declared in `<TreeNodesModel>`. `Switch` and `TryCatch` arrange their children by
parameter, so btcpp_xml and btcpp_write map them themselves (SWITCH_TAGS, TRY_CATCH); `Delay`, the
`Loop*` decorators and scripts of literals (btcpp_script) are read as a composition of ours (COMPOSED).
BT.CPP built-ins without an equivalent are in UNSUPPORTED with the nearest equivalent a refusal names. LIBRARY is BT.CPP's own list, with each
node's ports as its headers declare them: `library_table` (docs/interop.md) shows how each is read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..core.poses import is_number
from ..core.registry import NodeSpec


@dataclass(frozen=True)
class Builtin:
    ours: str
    tag: str
    fixed: dict[str, Any] = field(default_factory=dict)
    constants: dict[str, str] = field(default_factory=dict)
    ports: dict[str, str] = field(default_factory=dict)
    scale: dict[str, int] = field(default_factory=dict)

    def matches(self, params: dict[str, Any], spec: NodeSpec) -> bool:
        """Whether a node of our type with these parameters (defaults filled in) is this built-in; a scaled
        parameter must be a number (a `{key}` holds seconds, not BT.CPP's milliseconds)."""
        return (all(params.get(k, spec.params[k].default) == v for k, v in self.fixed.items())
                and all(is_number(params.get(k)) for k in self.scale))

    def accepts(self, attrs: dict[str, str]) -> bool:
        """Whether the element's attributes (BT.CPP's defaults filled in) are this form of the tag."""
        return all(attrs.get(k, BTCPP_DEFAULTS.get((self.tag, k))) == v for k, v in self.constants.items())

    def text(self) -> str:
        """This form as a docs table cell: our type, its fixed values, the tag's constants and the ports."""
        fixed = ", ".join(f"{k}: {str(v).lower() if isinstance(v, bool) else v}" for k, v in self.fixed.items())
        ports = ", ".join(f"{port} = `{ours}`" + (f" x {self.scale[ours]}" if ours in self.scale else "")
                          for ours, port in self.ports.items())
        form = " ".join(f'{k}="{v}"' for k, v in self.constants.items())
        return (f"`{self.ours}`" + (f" ({fixed})" if fixed else "") + (f" when {form}" if form else "")
                + (f"; {ports}" if ports else ""))


# The first form of our type that matches is the one written; the others are read only.
BUILTINS = (
    Builtin("ReactiveSequence", "ReactiveSequence"),
    Builtin("Sequence", "Sequence", fixed={"memory": True}),
    Builtin("Sequence", "ReactiveSequence", fixed={"memory": False}),
    Builtin("Sequence", "AsyncSequence", fixed={"memory": True}),
    Builtin("ReactiveFallback", "ReactiveFallback"),
    Builtin("Fallback", "Fallback", fixed={"memory": True}),
    Builtin("Fallback", "ReactiveFallback", fixed={"memory": False}),
    Builtin("Fallback", "AsyncFallback", fixed={"memory": True}),
    Builtin("Parallel", "Parallel", fixed={"success": "all"}, constants={"success_count": "-1", "failure_count": "1"}),
    Builtin("Parallel", "Parallel", fixed={"success": "one"}, constants={"success_count": "1", "failure_count": "1"}),
    Builtin("Retry", "RetryUntilSuccessful", ports={"attempts": "num_attempts"}),
    Builtin("Repeat", "Repeat", ports={"times": "num_cycles"}),
    Builtin("Inverter", "Inverter"),
    Builtin("ForceSuccess", "ForceSuccess"),
    Builtin("ForceFailure", "ForceFailure"),
    Builtin("OneShot", "RunOnce", constants={"then_skip": "false"}),
    Builtin("Timeout", "Timeout", ports={"seconds": "msec"}, scale={"seconds": 1000}),
    Builtin("Wait", "Sleep", ports={"seconds": "msec"}, scale={"seconds": 1000}),
    Builtin("Success", "AlwaysSuccess"),
    Builtin("Failure", "AlwaysFailure"),
    Builtin("SetBlackboard", "SetBlackboard", ports={"key": "output_key", "value": "value"}),
)
BTCPP_DEFAULTS = {("Parallel", "success_count"): "-1", ("Parallel", "failure_count"): "1",
                  ("RunOnce", "then_skip"): "true"}
# ports whose -1 means "forever" in BT.CPP; ours count a bounded number of times
FOREVER = {("RetryUntilSuccessful", "num_attempts"): "Retry", ("Repeat", "num_cycles"): "Repeat"}
# Switch: `<SwitchN variable=".." case_1=".." .. case_N="..">` with N case children and the default last
SWITCH_TAGS = {f"Switch{n}": n for n in range(2, 7)}
TRY_CATCH = "TryCatch"  # `<TryCatch>`: the try children, then the catch child; catch_on_halt="false" only
STRUCTURED_TYPES = frozenset({"Switch", TRY_CATCH})
BUILTIN_TYPES = frozenset(b.ours for b in BUILTINS) | STRUCTURED_TYPES
SCALED_TYPES = frozenset(b.ours for b in BUILTINS if b.scale)  # custom nodes when the value is a `{key}`

SET_NODE, CHECK_NODE = "SetBlackboard (key, value)", "CheckBlackboard (key, equals or exists)"
# Read as a composition of ours (btcpp_xml); written back as that composition.
DELAY = "Delay"
LOOP_TYPES = {"LoopInt": "integer", "LoopBool": "boolean", "LoopDouble": "number", "LoopString": "string"}
SCRIPT_TAGS = ("Script", "ScriptCondition", "Precondition")  # scripts of literals (btcpp_script)
COMPOSED = {
    DELAY: "`Sequence` (memory: true) of `Wait` (seconds = delay_msec / 1000) and the child",
    "Script": "`SetBlackboard` (key, value) for `key := literal` (`=` too), a `Sequence` of them for several "
              "(`a := 1; b := 'x'`); other scripts refused",
    "ScriptCondition": "`CheckBlackboard` (key, equals) for `key == literal`, in an `Inverter` for `!=`; other "
                       "scripts refused",
    "Precondition": "`Sequence` (memory: true) of the `CheckBlackboard` its `if` is (as ScriptCondition's code) "
                    "and the child; else=\"FAILURE\" only",
    **dict.fromkeys(LOOP_TYPES, "`ForEach`: items = queue (a `{key}` or `a;b;c`), as = the key of value "
                                "`{key}`; if_empty SUCCESS only (ours leaves a `{key}` queue as it was: "
                                "BT.CPP's pops it)"),
}

UNSUPPORTED = {
    "IfThenElse": "nearest: Switch on an entry (variable, cases, default), or a Fallback of a Sequence "
                  "[condition, then] and else, which runs else also when then fails",
    "WhileDoElse": "nearest: a ReactiveSequence of the condition and the do branch, which halts do when the "
                   "condition fails (with no else branch)",
    "SequenceWithMemory": "nearest: Sequence (memory: true, BT.CPP's Sequence), which starts again at the "
                          "first child after a failure where SequenceWithMemory resumes at the failed child",
    "ParallelAll": "nearest: Parallel (success: all), which halts the other children at the first failure "
                   "where ParallelAll lets them finish",
    "KeepRunningUntilFailure": "nearest: Repeat (times), which stops after that many successes",
    "UnsetBlackboard": f"an entry cannot be removed; nearest: {SET_NODE} to overwrite it",
    **dict.fromkeys(("WasEntryUpdated", "SkipUnlessUpdated", "WaitValueUpdate"),
                    f"nearest: {CHECK_NODE}, which tests the value, not whether it was written since"),
    # in BT.CPP's library, registered by the application
    "ManualSelector": "nearest: AskHuman (a person confirms or refuses)",
    **dict.fromkeys(("PopFromQueue", "ConsumeQueue"), "nearest: ForEach (items, as)"),
    "QueueSize": "nearest: none (ForEach runs over a list without its size)",
    "TestNode": "nearest: Success, Failure or Wait (seconds)",
}
# Forms of a mapped tag that have no equivalent: the nearest one named
FORMS = {
    "Script": f"only assignments of literals are read (`key := 3; text := 'hi'`); nearest: {SET_NODE}, a value "
              "\"{other}\" copying an entry",
    "ScriptCondition": f"only a test of one entry against a literal is read (`key == 3`, `key != 'hi'`); nearest: "
                       f"{CHECK_NODE}",
    "Precondition": "only if=\"key == literal\" (or !=) with else=\"FAILURE\" and one child is read; nearest: a "
                    f"Sequence of {CHECK_NODE} and the child",
    "Parallel": 'nearest: Parallel success all (success_count="-1" failure_count="1") or one '
                '(success_count="1" failure_count="1")',
    "RunOnce": "nearest: OneShot (then_skip=\"false\"), which returns the child's first result again where "
               "then_skip=\"true\" skips the node",
}
# attributes of any BT.CPP node: pre- and post-condition scripts (refused), and what Groot2 and BT.CPP's
# writer add for their own use (ignored)
CONDITION_ATTRIBUTES = ("_skipIf", "_successIf", "_failureIf", "_while",
                        "_onSuccess", "_onFailure", "_post", "_onHalted")
METADATA_ATTRIBUTES = ("_uid", "_fullpath", "_description")

MODEL_KINDS = {"action": "Action", "condition": "Condition", "composite": "Control", "decorator": "Decorator"}
CPP_TYPES = {"string": "std::string", "number": "double", "integer": "int", "boolean": "bool"}

# BT.CPP 4's built-in node types and their ports: src/bt_factory.cpp (the BehaviorTreeFactory constructor)
# and include/behaviortree_cpp/{actions,controls,decorators}/ of BehaviorTree.CPP 4.10.0
# (commit 879522c75cce5e67f3dd7b5591bcb96eb3557a42), in that order.
LIBRARY = {
    "Fallback": (), "AsyncFallback": (), "Sequence": (), "AsyncSequence": (), "SequenceWithMemory": (),
    "Parallel": ("success_count", "failure_count"), "ParallelAll": ("max_failures",),
    "ReactiveSequence": (), "ReactiveFallback": (), "IfThenElse": (), "WhileDoElse": (),
    "TryCatch": ("catch_on_halt",), "Inverter": (), "RetryUntilSuccessful": ("num_attempts",),
    "KeepRunningUntilFailure": (), "Repeat": ("num_cycles",), "Timeout": ("msec",), "Delay": ("delay_msec",),
    "RunOnce": ("then_skip",), "ForceSuccess": (), "ForceFailure": (), "AlwaysSuccess": (), "AlwaysFailure": (),
    "Script": ("code",), "ScriptCondition": ("code",), "SetBlackboard": ("value", "output_key"),
    "Sleep": ("msec",), "UnsetBlackboard": ("key",), "SubTree": ("ID", "_autoremap", "its ports"),
    "Precondition": ("if", "else"),
    **{tag: ("variable", *(f"case_{i}" for i in range(1, n + 1))) for tag, n in SWITCH_TAGS.items()},
    **dict.fromkeys(LOOP_TYPES, ("queue", "if_empty", "value")),
    "WasEntryUpdated": ("entry",), "SkipUnlessUpdated": ("entry",), "WaitValueUpdate": ("entry",),
}
# nodes of BT.CPP's library that an application registers itself (templates and test helpers)
APPLICATION_REGISTERED = ("ManualSelector", "PopFromQueue", "ConsumeQueue", "QueueSize", "TestNode")

BTCPP_TAGS = frozenset(LIBRARY) | frozenset(UNSUPPORTED)

_STRUCTURED_TEXT = {
    "SubTree": "`SubTree` (ref = ID, the ports its arguments; `{=}` and `_autoremap=\"true\"` remap to the same "
               "name)",
    TRY_CATCH: "`TryCatch`: the children but the last are `try`, the last is `catch`; catch_on_halt=\"false\" only",
    **{tag: f"`Switch` of {n} cases: variable = `variable`, case_1..case_{n} the labels of the first {n} "
            "children, the last child `default` (a bare `AlwaysFailure`: none)" for tag, n in SWITCH_TAGS.items()},
}


def custom_type(type_name: str) -> bool:
    """Whether nodes of our type can be written as BT.CPP custom nodes of that name (so are modelled)."""
    return type_name not in BTCPP_TAGS and (type_name not in BUILTIN_TYPES or type_name in SCALED_TYPES)


def builtin_for(spec: NodeSpec, params: dict[str, Any]) -> Builtin | None:
    """The BT.CPP built-in a node of ours is, or None for a custom node."""
    return next((b for b in BUILTINS if b.ours == spec.type and b.matches(params, spec)), None)


def builtins_of_tag(tag: str) -> list[Builtin]:
    return [b for b in BUILTINS if b.tag == tag]


def reading(tag: str) -> str:
    """How a BT.CPP element of this tag is read, as a docs table cell (refusals name the nearest equivalent)."""
    if tag in UNSUPPORTED:
        return f"refused: {UNSUPPORTED[tag]}"
    if tag in COMPOSED:
        return COMPOSED[tag]
    if tag in _STRUCTURED_TEXT:
        return _STRUCTURED_TEXT[tag]
    forms = builtins_of_tag(tag)
    if not forms:
        raise KeyError(f"BT.CPP's {tag} has no reading in btcpp_map")
    text = "; ".join(b.text() for b in forms)
    forever = [f"{port}=\"-1\" (forever) refused" for (t, port) in FOREVER if t == tag]
    return "; ".join([text, *forever, *(["other forms refused"] if tag in FORMS else [])])


def library_table() -> str:
    """The markdown table of BT.CPP 4's node library and how each node is read (docs/interop.md)."""
    rows = ["| BT.CPP 4 node | its ports | read as |", "| --- | --- | --- |"]
    rows += [f"| `{tag}` | {', '.join(ports) or '-'} | {reading(tag)} |" for tag, ports in LIBRARY.items()]
    rows += [f"| `{tag}` (registered by the application) | - | {reading(tag)} |" for tag in APPLICATION_REGISTERED]
    return "\n".join(rows) + "\n"
