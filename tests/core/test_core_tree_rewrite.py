"""The shipped trees' rewrite with `_autoremap`, `{=}` and version 2 (no `memory:` flags) builds the same
trees as the explicit files before it: the same nodes, parameters, Fallback memory and subtree bindings.

The two versions are read from git: the commit that first wrote `_autoremap` into trees/ and its parent.
Once the history holds them the comparison keeps checking the reader's expansion of the shorthand, whatever
the trees become later."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from py_trees.common import Status

from bt_runtime.core.registry import REGISTRY, Param, Registry, register_node
from bt_runtime.nodes.base import Leaf
from bt_runtime.nodes.core import SubTreeInstance
from bt_runtime.tree.loader import build_tree
from bt_runtime.tree.treefile import read_tree

ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True,
                          timeout=60).stdout


def _rewrite_commit() -> str | None:
    try:
        found = _git("log", "--reverse", "--format=%H", "-S_autoremap", "--", "trees/").split()
        _git("rev-parse", "--verify", f"{found[0]}^")  # a shallow clone may lack the parent
    except (OSError, IndexError, subprocess.CalledProcessError):
        return None
    return found[0]


REWRITE = _rewrite_commit()


def _checkout(commit: str, folder: Path) -> list[str]:
    """trees/*.yaml of `commit` written into `folder`; their names."""
    folder.mkdir()
    names = [Path(p).name for p in _git("ls-tree", "--name-only", f"{commit}:trees/").split() if p.endswith(".yaml")]
    for name in names:
        (folder / name).write_text(_git("show", f"{commit}:trees/{name}"))
    return names


def _dump(behaviour) -> dict:
    """A built node without where it is written: type, name, parameters, memory, bindings, children."""
    out = {"type": behaviour.node_type, "name": behaviour.name,
           "params": json.loads(json.dumps(behaviour.yaml_params, sort_keys=True, default=str)),
           "memory": getattr(behaviour, "memory", None)}
    if isinstance(behaviour, SubTreeInstance):
        out["bindings"] = dict(sorted(behaviour.args.scope.bindings.items()))
    out["children"] = [_dump(child) for child in behaviour.children]
    return out


def _retired_node_types(monkeypatch) -> None:
    """The node types the trees of then used and today's registry no longer has, as inert stand-ins with
    their parameters of then (SceneSetup: the trees' `setup:` since)."""
    retired = Registry()

    @register_node("SceneSetup", kind="action", registry=retired,
                   params=[Param("uncap", "array", default=[]), Param("cap", "array", default=[])])
    class SceneSetup(Leaf):
        def update(self) -> Status:
            return Status.SUCCESS

    for name in retired.names():
        monkeypatch.setitem(REGISTRY._specs, name, retired.spec(name))


@pytest.mark.skipif(REWRITE is None, reason="needs the git history of trees/ (the rewrite commit)")
def test_the_rewritten_trees_build_as_the_explicit_ones(tmp_path, monkeypatch):
    _retired_node_types(monkeypatch)
    before = _checkout(f"{REWRITE}^", tmp_path / "before")
    after = _checkout(REWRITE, tmp_path / "after")
    assert before == after
    for name in after:
        old, new = (read_tree(tmp_path / side / name) for side in ("before", "after"))
        assert (old.blackboard, sorted(old.subtrees)) == (new.blackboard, sorted(new.subtrees)), name
        assert _dump(build_tree(old).root) == _dump(build_tree(new).root), name


def test_the_shipped_trees_write_no_plumbing():
    """No `x: "{x}"` SubTree argument (`_autoremap` or `x: "{=}"` says it) and no `memory:` flag (version 2's
    Fallback remembers; ReactiveFallback re-checks) in trees/."""
    import yaml

    found = {"pass-through": [], "memory": []}

    def walk(node, where):
        if isinstance(node, dict):
            args = node.get("SubTree") if isinstance(node.get("SubTree"), dict) else {}
            found["pass-through"] += [f"{where}: {k}" for k, v in args.items() if v == "{" + str(k) + "}"]
            found["memory"] += [where] if "memory" in node else []
            for value in node.values():
                walk(value, where)
        elif isinstance(node, list):
            for value in node:
                walk(value, where)

    for path in sorted((ROOT / "trees").rglob("*.yaml")):
        walk(yaml.safe_load(path.read_text()), path.name)
    assert found == {"pass-through": [], "memory": []}
