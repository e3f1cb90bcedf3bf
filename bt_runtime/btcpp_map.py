"""Which bt_runtime node types are BehaviorTree.CPP 4 built-ins, and under which tag and port names.

A `Builtin` says: our type `ours` with the parameter values `fixed` is BT.CPP's `<tag>` with the
attributes `constants`; our parameters `ports` are its ports of other names, multiplied by `scale`
(seconds to milliseconds). The other core and robot node types are custom BT.CPP nodes of the same
name and parameters, declared in `<TreeNodesModel>`. `Switch` and `TryCatch` arrange their children by
parameter, so btcpp_xml and btcpp_write map them themselves (SWITCH_TAGS, TRY_CATCH). BT.CPP built-ins without an equivalent
here are listed in UNSUPPORTED with the reason a refusal gives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .registry import NodeSpec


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
                and all(_is_number(params.get(k)) for k in self.scale))

    def accepts(self, attrs: dict[str, str]) -> bool:
        """Whether the element's attributes (BT.CPP's defaults filled in) are this form of the tag."""
        return all(attrs.get(k, BTCPP_DEFAULTS.get((self.tag, k))) == v for k, v in self.constants.items())


BUILTINS = (
    Builtin("ReactiveSequence", "ReactiveSequence"),
    Builtin("Sequence", "Sequence", fixed={"memory": True}),
    Builtin("Sequence", "ReactiveSequence", fixed={"memory": False}),
    Builtin("Fallback", "Fallback", fixed={"memory": True}),
    Builtin("Fallback", "ReactiveFallback", fixed={"memory": False}),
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
# Switch: `<SwitchN variable=".." case_1=".." .. case_N="..">` with N case children and the default last
SWITCH_TAGS = {f"Switch{n}": n for n in range(2, 7)}
TRY_CATCH = "TryCatch"  # `<TryCatch>`: the try children, then the catch child; catch_on_halt="false" only
STRUCTURED_TYPES = frozenset({"Switch", TRY_CATCH})
BUILTIN_TYPES = frozenset(b.ours for b in BUILTINS) | STRUCTURED_TYPES
SCALED_TYPES = frozenset(b.ours for b in BUILTINS if b.scale)  # custom nodes when the value is a `{key}`

_SCRIPT = "BT.CPP scripts are not supported: write the logic as nodes (SetBlackboard, CheckBlackboard)"
_CONTROL = "is a BT.CPP built-in without a bt-runtime equivalent"
UNSUPPORTED = {
    **dict.fromkeys(("Script", "ScriptCondition"), _SCRIPT),
    **dict.fromkeys(("IfThenElse", "WhileDoElse", "ParallelAll", "SequenceWithMemory", "ManualSelector",
                     "KeepRunningUntilFailure", "Delay", "Precondition", "LoopInt", "LoopDouble", "LoopString", "LoopBool",
                     "EntryUpdated", "SkipUnlessUpdated", "WaitValueUpdate", "WasEntryUpdated",
                     "UnsetBlackboard", "PopFromQueue", "QueueSize", "AlwaysRunning"), _CONTROL),
}
# attributes of any BT.CPP node: pre- and post-condition scripts (refused), and what Groot2 and BT.CPP's
# writer add for their own use (ignored)
CONDITION_ATTRIBUTES = ("_skipIf", "_successIf", "_failureIf", "_while",
                        "_onSuccess", "_onFailure", "_post", "_onHalted")
METADATA_ATTRIBUTES = ("_uid", "_fullpath", "_description")

MODEL_KINDS = {"action": "Action", "condition": "Condition", "composite": "Control", "decorator": "Decorator"}
CPP_TYPES = {"string": "std::string", "number": "double", "integer": "int", "boolean": "bool"}


BTCPP_TAGS = frozenset({b.tag for b in BUILTINS} | set(UNSUPPORTED) | set(SWITCH_TAGS) | {"SubTree", TRY_CATCH})


def custom_type(type_name: str) -> bool:
    """Whether nodes of our type can be written as BT.CPP custom nodes of that name (so are modelled)."""
    return type_name not in BTCPP_TAGS and (type_name not in BUILTIN_TYPES or type_name in SCALED_TYPES)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def builtin_for(spec: NodeSpec, params: dict[str, Any]) -> Builtin | None:
    """The BT.CPP built-in a node of ours is, or None for a custom node."""
    return next((b for b in BUILTINS if b.ours == spec.type and b.matches(params, spec)), None)


def builtins_of_tag(tag: str) -> list[Builtin]:
    return [b for b in BUILTINS if b.tag == tag]
