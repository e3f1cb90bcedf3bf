"""`bt-runtime convert`: a checked tree (YAML or BT.CPP 4 XML) written as the other format.

The YAML written holds the included subtrees inline, so the file stands alone like the XML does.
"""

from __future__ import annotations

import sys
from typing import Any

import yaml

from .btcpp_write import NotExpressible, write_xml
from .errors import UserError
from .treefile import SUBTREE_TYPE, NodeDecl, TreeDoc


def tree_data(doc: TreeDoc) -> dict[str, Any]:
    """The tree-file data (format version 1) of a checked tree."""
    data: dict[str, Any] = {"version": 1, "name": doc.name}
    if doc.description:
        data["description"] = doc.description
    if doc.plugins:
        data["plugins"] = list(doc.plugins)
    if doc.blackboard:
        data["blackboard"] = dict(doc.blackboard)
    if doc.poses:
        data["poses"] = {name: pose.written for name, pose in doc.poses.items()}
    if doc.expect_data is not None:
        data["expect"] = doc.expect_data
    data["root"] = node_data(doc.root)
    subtrees = {}
    for name, definition in doc.subtrees.items():
        body: dict[str, Any] = {"description": definition.description} if definition.description else {}
        ports = {}
        for port in definition.ports.values():
            spec = {"required": True} if port.required else {"default": port.default} if port.default is not None else {}
            ports[port.name] = {**spec, **({"choices": list(port.choices)} if port.choices else {}),
                                **({"doc": port.doc} if port.doc else {})} or None
        if ports:
            body["ports"] = ports
        body["root"] = node_data(definition.root)
        subtrees[name] = body
    if subtrees:
        data["subtrees"] = subtrees
    return data


def node_data(decl: NodeDecl) -> Any:
    """One node as tree-file data: `Type` without parameters, else `{Type: {parameters}}`."""
    if decl.type == SUBTREE_TYPE:
        params = {"ref": decl.params["ref"], **({"name": decl.name} if decl.name != decl.params["ref"] else {}),
                  **decl.args}
    else:
        params = dict(decl.params)
        for key, branch in decl.branches.items():
            if isinstance(branch, dict):
                params[key] = {label: node_data(child) for label, child in branch.items()}
            else:
                params[key] = [node_data(c) for c in branch] if isinstance(branch, list) else node_data(branch)
    return {decl.type: params} if params else decl.type


def convert(doc: TreeDoc, to: str) -> str:
    """The tree as `xml` or `yaml` text; raises UserError naming what the target cannot express."""
    if to == "yaml":
        return yaml.safe_dump(tree_data(doc), sort_keys=False, allow_unicode=True, width=110, default_flow_style=None)
    if doc.expect_data is not None:  # evaluation data, not part of the tree BT.CPP runs
        print(f"warning: {doc.path}: its 'expect' section is left out of the XML (BT.CPP has none)", file=sys.stderr)
    try:
        return write_xml(doc)
    except NotExpressible as exc:
        raise UserError(f"{doc.path}: cannot be written as BT.CPP XML: {exc}") from None
