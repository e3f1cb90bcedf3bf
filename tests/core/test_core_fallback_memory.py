"""Fallback's memory by format version (version 2: BT.CPP's Fallback, which resumes at the running child),
ReactiveFallback, the version 1 warning, and ForEach's `until: success` (LOCATE's idiom)."""

from __future__ import annotations

import logging
import textwrap

import core_test_nodes
import pytest
from helpers import events, tick
from py_trees.common import Status

from bt_runtime import load_tree
from bt_runtime.cli.main import main

RETRYING = """
root:
  {type}:
    children:
      - Scripted: {{name: first, script: [FAILURE]}}
      - Scripted: {{name: second, script: [RUNNING, RUNNING, SUCCESS]}}
"""


def _tree(tmp_path, version: int, body: str, name: str = "tree.yaml"):
    path = tmp_path / name
    path.write_text(f"version: {version}\nplugins: [core_test_nodes]\n" + textwrap.dedent(body))
    return path


@pytest.mark.parametrize(("version", "node", "first_ticks"), [
    (2, "Fallback", 1),           # remembers the running child
    (1, "Fallback", 3),           # version 1: re-checks, as it always did
    (2, "ReactiveFallback", 3),
    (1, "ReactiveFallback", 3),
    (1, "{Fallback: {memory: true, children: []}}", 1),
])
def test_fallback_memory_follows_the_file_version_unless_written(tmp_path, version, node, first_ticks):
    body = RETRYING.format(type=node.split(":")[0].strip("{") if node.startswith("{") else node)
    if node.startswith("{"):
        body = body.replace("    children:", "    memory: true\n    children:")
    core_test_nodes.EVENTS.clear()
    tree = load_tree(_tree(tmp_path, version, body))
    assert tick(tree, 3) == Status.SUCCESS
    assert len(events("tick", "first")) == first_ticks


def test_an_included_file_keeps_its_own_version(tmp_path):
    _tree(tmp_path, 2, "subtrees:\n  TRY:\n    root:\n" + textwrap.indent(RETRYING.format(type="Fallback")
                                                                          .replace("root:\n", ""), "    ")
          + "root: Success\n", "lib.yaml")
    core_test_nodes.EVENTS.clear()
    tree = load_tree(_tree(tmp_path, 1, "include: [lib.yaml]\nroot: {SubTree: {ref: TRY}}\n"))
    assert tick(tree, 3) == Status.SUCCESS
    assert len(events("tick", "first")) == 1


def test_validate_warns_once_about_a_version_1_fallback_without_memory(tmp_path, capsys, caplog):
    path = _tree(tmp_path, 1, RETRYING.format(type="Fallback"))
    quiet = _tree(tmp_path, 1, RETRYING.format(type="ReactiveFallback"), "quiet.yaml")
    with caplog.at_level(logging.WARNING, logger="bt_runtime.tree.treefile"):
        assert main(["validate", "--allow-plugins", str(path), str(path), str(quiet)]) == 0
    assert capsys.readouterr().out.count(": ok") == 3
    assert [r.getMessage() for r in caplog.records] == [
        f"{path}:5:3: warning: in a version 1 file a Fallback without 'memory' re-checks its earlier children on "
        "every tick (BT.CPP's Fallback resumes at the running child): write ReactiveFallback to keep that, or "
        "'memory: true' to resume (the default from version 2)"]


@pytest.mark.parametrize(("items", "ticks", "status", "ran"), [
    ("[a, b, c]", 2, Status.SUCCESS, ["a", "b"]),   # b succeeds: c is not tried
    ("[a, c]", 2, Status.FAILURE, ["a", "c"]),      # every item fails
    ("[]", 1, Status.FAILURE, []),                 # nothing succeeded
])
def test_foreach_until_success_stops_at_the_first_success(tmp_path, items, ticks, status, ran):
    core_test_nodes.EVENTS.clear()
    tree = load_tree(_tree(tmp_path, 2, f"""
        root:
          ForEach:
            items: {items}
            as: view
            until: success
            child:
              Switch:
                variable: "{{view}}"
                cases:
                  a: {{Scripted: {{name: a, script: [FAILURE]}}}}
                  b: {{Scripted: {{name: b}}}}
                  c: {{Scripted: {{name: c, script: [FAILURE]}}}}
    """))
    assert tick(tree, ticks) == status
    assert [e[1] for e in events("init")] == ran
