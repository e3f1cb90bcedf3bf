"""A tree file is read only up to 2 MB (red-team A5: a 50 MB file of 1.2 million Log nodes grew `validate`
past 4 GB; reading costs about 180 times a file's size): a larger one is refused at once, naming its size."""

from __future__ import annotations

import time

import pytest

from bt_runtime.tree.treefile import read_tree
from bt_runtime.tree.yamlsource import MAX_FILE_BYTES
from bt_runtime.util.errors import TreeError

HEAD = "version: 1\nname: big\nroot:\n  Sequence:\n    children:\n"


def test_a_tree_file_over_the_limit_is_refused_before_it_is_parsed(tmp_path):
    path = tmp_path / "big.yaml"
    line = "      - Log: {message: m}\n"
    path.write_text(HEAD + line * ((MAX_FILE_BYTES - len(HEAD)) // len(line) + 1))
    assert path.stat().st_size > MAX_FILE_BYTES == 2 * 2**20
    started = time.monotonic()
    with pytest.raises(TreeError, match=r"big.yaml:1:1: cannot read file: larger than 2 MB"):
        read_tree(path)
    assert time.monotonic() - started < 1.0


def test_a_tree_file_under_the_limit_is_read(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(HEAD + "      - Log: {message: m}\n" * 200)
    assert len(read_tree(path).root.children) == 200
