"""A SubTree's `_autoremap: true` and the `"{=}"` argument (BT.CPP 4's spellings): ports bound by name."""

from __future__ import annotations

import textwrap

import pytest
from helpers import build, run, tree_file

from bt_runtime.tree.treefile import read_tree
from bt_runtime.util.errors import TreeError

SAY_DEF = """
  SAY:
    ports:
      object: {required: true}
      method: {default: bc}
      spot: {default: floor}
      said: {}
    root: {SetBlackboard: {key: said, value: "{object} {method} {spot}"}}
"""
SAY = "subtrees:" + SAY_DEF


def _with_say(body: str) -> str:
    return textwrap.dedent(body) + SAY


def test_autoremap_binds_the_ports_the_caller_has_and_leaves_the_others_at_their_defaults(tmp_path):
    tree = build(tmp_path, textwrap.dedent("""
        blackboard: {object: cube}
        root:
          Sequence:
            children:
              - SetBlackboard: {key: spot, value: tray}
              - SubTree: {ref: SAY, _autoremap: true, method: dmp}
              - CheckBlackboard: {key: said, exists: true}
              - SubTree: {ref: OUTER, object: ball}
        subtrees:
          OUTER:
            ports:
              object: {required: true}
            root: {SubTree: {ref: SAY, _autoremap: true, said: "{/outer}"}}
    """) + SAY_DEF)
    assert run(tree).status.name == "SUCCESS"
    # root: object from its blackboard, spot written by its own node, said named by its own node; method given
    assert tree.blackboard.get("/said") == "cube dmp tray"
    # inside OUTER: only its port `object` is its entry; method and spot keep SAY's defaults
    assert tree.blackboard.get("/outer") == "ball bc floor"
    assert not tree.blackboard.exists("/method")


def test_same_name_argument_is_the_entry_of_the_port_or_parameter_name(tmp_path):
    tree = build(tmp_path, _with_say("""
        blackboard: {object: cube, value: 7}
        root:
          Sequence:
            children:
              - SubTree: {ref: SAY, object: "{=}", said: "{=}"}
              - SetBlackboard: {key: copy, value: "{=}"}
    """))
    assert run(tree).status.name == "SUCCESS"
    assert tree.blackboard.get("/said") == "cube bc floor"
    assert tree.blackboard.get("/copy") == 7
    assert read_tree(tree.doc.path).root.children[0].args == {"object": "{object}", "said": "{said}"}


def test_autoremap_is_written_out_when_the_file_is_read(tmp_path):
    """What `show`, `convert` and the XML writer see: the bound ports as explicit arguments."""
    path = tree_file(tmp_path, _with_say("""
        blackboard: {object: cube, method: gmm}
        root: {SubTree: {ref: SAY, _autoremap: true, spot: "{=}"}}
    """))
    assert read_tree(path).root.args == {"object": "{object}", "method": "{method}", "spot": "{spot}"}


@pytest.mark.parametrize(("body", "message"), [
    ("root: {SubTree: {ref: SAY, _autoremap: yes please}}",
     "4:40: SubTree: '_autoremap' must be true or false"),
    ("root: {SubTree: {ref: SAY, _autoremap: true}}",
     "SubTree 'SAY': missing required port 'object' (_autoremap: the caller has no entry 'object')"),
    ("root: {SubTree: {ref: T, x: 1}}\nsubtrees:\n  T:\n    ports: {_autoremap: {}}\n    root: Success",
     "'_autoremap' is not a port name"),
])
def test_autoremap_mistakes_are_reported_where_they_are(tmp_path, body, message):
    path = tree_file(tmp_path, "blackboard: {said: x}\n" + body + ("" if "subtrees" in body else "\n" + SAY))
    with pytest.raises(TreeError) as err:
        read_tree(path)
    assert message in str(err.value)
