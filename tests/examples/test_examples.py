"""Every lesson in examples/ runs to its end, as a reader would run it, and says what it showed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
EXPECTED = {  # the line each lesson prints when it worked
    "01_tree_without_robot.py": "the last order handled: blue_cube",
    "02_custom_node.py": "custom_node: SUCCESS after 5 ticks",
    "03_tree_in_mujoco.py": "tree_in_mujoco: SUCCESS",
    "04_learn_a_skill_from_demos.py": "within the limits:",
    "05_plugin_package/run.py": "plugin_demo: SUCCESS",
}
SLOW = {"03_tree_in_mujoco.py", "04_learn_a_skill_from_demos.py", "05_plugin_package/run.py"}  # 6-10 s each here


def lessons() -> list[str]:
    return sorted(str(p.relative_to(EXAMPLES)) for p in [*EXAMPLES.glob("[0-9][0-9]_*.py"),
                                                          *EXAMPLES.glob("[0-9][0-9]_*/run.py")])


def test_every_lesson_is_run_here():
    assert lessons() == sorted(EXPECTED)


@pytest.mark.parametrize("lesson", [pytest.param(name, marks=[pytest.mark.slow] if name in SLOW else [])
                                    for name in lessons()])
def test_lesson_runs(lesson):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's packages, wherever the venv points
    proc = subprocess.run([sys.executable, str(EXAMPLES / lesson)], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert EXPECTED[lesson] in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
