"""Every dotted name of the project's code in docs/design.md's diagrams (`drivers.execution.time_path`,
`bt_runtime.tree.loader.build_tree`) is a real module, class, function or attribute."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NAME = re.compile(r"(?<![\w.])((?:bt_runtime|drivers|skills|perception)(?:\.\w+)+)")


def diagram_names(text: str) -> list[str]:
    """The dotted names in the fenced blocks of `text`."""
    blocks = re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.S | re.M)
    return sorted({name for block in blocks for name in NAME.findall(block)})


def resolves(name: str) -> bool:
    """Whether `name` is a module, or an attribute path from the longest module prefix of it."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_the_checker_tells_a_real_name_from_a_made_up_one():
    assert diagram_names("x\n```\na -drivers.robot.Robot.prepare-> b, drivers.nope.f()\n```\n") == \
        ["drivers.nope.f", "drivers.robot.Robot.prepare"]
    assert resolves("drivers.robot.Robot.prepare") and not resolves("drivers.nope.f")
    assert not resolves("drivers.robot.Robot.no_such_method")


@pytest.mark.parametrize("name", diagram_names((ROOT / "docs" / "design.md").read_text(encoding="utf-8")))
def test_the_design_diagram_names_real_code(name):
    assert resolves(name), f"docs/design.md names {name}, which is not in the code"
