"""The exit statuses the README and `bt-runtime --help` promise are the ones the code defines, each with
the meaning its constant names (bt_runtime/util/errors.py)."""

from __future__ import annotations

import re
from pathlib import Path

from bt_runtime.cli import main as cli
from bt_runtime.util import errors

ROOT = Path(__file__).resolve().parents[1]
# what each constant's documented meaning must say
MEANINGS = {"EXIT_OK": "success", "EXIT_FAILURE": "failed", "EXIT_INVALID": "invalid", "EXIT_CRASHED": "raised",
            "EXIT_INTERRUPTED": "interrupted"}


def documented(text: str) -> dict[int, str]:
    """{status: meaning} of the first `Exit status: 0 success, 1 ..., 130 interrupted` sentence in `text`."""
    start = text.index("Exit status: ") + len("Exit status: ")
    sentence = re.sub(r"\([^)]*\)", "", " ".join(text[start:start + 400].split()))   # asides in brackets
    sentence = re.split(r"\.(?:\s|$)", sentence)[0]
    return {int(code): meaning.strip(" .") for code, meaning in re.findall(r"\b(\d+) ([^,\d]+)", sentence)}


def test_the_code_defines_one_meaning_per_status():
    assert set(MEANINGS) == {name for name in vars(errors) if name.startswith("EXIT_")}


def test_readme_and_help_list_the_statuses_the_code_defines():
    codes = {getattr(errors, name): word for name, word in MEANINGS.items()}
    for where, text in (("README.md", (ROOT / "README.md").read_text()), ("bt-runtime --help", cli.__doc__)):
        listed = documented(text)
        assert set(listed) == set(codes), f"{where} lists {sorted(listed)}, the code defines {sorted(codes)}"
        for code, word in codes.items():
            assert word in listed[code], f"{where}: exit status {code} is '{listed[code]}', not '{word}'"
