"""Every repository path and test file that the docs (*.md) and the docstrings name exists.

A path is a word starting with one of the repository's top-level folders (`drivers/xarm/robot.py`,
`tests/bus/`), or a test file name (`test_*.py`) anywhere; globs and `<placeholders>` are skipped, a
`::test` suffix is dropped. Test file names alone must exist somewhere under tests/.
"""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOP = ("bt_runtime", "skills", "perception", "drivers", "trees", "tests", "docs", "bench", "examples", "data", ".ci")
FOLDERS = "|".join(re.escape(t) for t in TOP)
PATH = re.compile(r"(?<![\w./-])((?:" + FOLDERS + r")/[\w./*<>{}-]*)")
TEST_FILE = re.compile(r"(?<![\w/.-])(test_\w+\.py)\b")


def tracked(pattern: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", pattern],
                         capture_output=True, text=True, cwd=ROOT, check=True).stdout
    return [ROOT / line for line in out.splitlines() if (ROOT / line).exists()]


def docstrings(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                found.append((getattr(node, "lineno", 1), doc))
    return found


def texts() -> list[tuple[str, str]]:
    """(where, text) of every Markdown file and every docstring in the repository."""
    out = [(str(p.relative_to(ROOT)), p.read_text(encoding="utf-8")) for p in tracked("*.md")]
    for p in tracked("*.py"):
        out += [(f"{p.relative_to(ROOT)}:{line}", doc) for line, doc in docstrings(p)]
    return out


def missing_in(text: str, test_files: set[str]) -> list[str]:
    missing = []
    for match in PATH.finditer(text):
        path = match.group(1).split("::")[0].rstrip(".,:;)")
        if any(c in path for c in "*<>{}") or path.endswith("..."):
            continue
        if not (ROOT / path).exists():
            missing.append(path)
    missing += [name for name in TEST_FILE.findall(text) if name not in test_files]
    return missing


def test_the_checker_finds_a_missing_path_and_a_missing_test_file():
    text = "see drivers/robot.py, drivers/no_such.py, tests/core/, test_no_such.py and trees/*.yaml"
    assert missing_in(text, {"test_core_docs.py"}) == ["drivers/no_such.py", "test_no_such.py"]


def test_every_path_named_in_docs_and_docstrings_exists():
    test_files = {p.name for p in (ROOT / "tests").rglob("test_*.py")}
    problems = [f"{where}: {path}" for where, text in texts() for path in missing_in(text, test_files)]
    assert not problems, "named but not in the repository:\n" + "\n".join(problems)
