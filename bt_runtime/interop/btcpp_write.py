"""Writing BehaviorTree.CPP 4 XML: `write_xml` writes a checked tree with the `<TreeNodesModel>` that lets
Groot2 open, edit and save it with our node types and their ports; `node_models_xml` is that model alone
(`bt-runtime nodes --format btcpp`). The mapping is `bt_runtime.tree.btcpp_xml`'s, read the other way; what
BT.CPP cannot express is refused (`NotExpressible`) naming the node or port.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from ..core.registry import CHILD_TYPES, REGISTRY, NodeSpec, Registry
from ..tree import btcpp_map as bmap
from ..tree import btcpp_values
from ..tree.btcpp_xml import FORMAT, SUBTREE

if TYPE_CHECKING:
    from ..tree.treefile import NodeDecl, TreeDoc


class NotExpressible(ValueError):
    """A tree that BT.CPP 4 XML cannot express; the message names the node or port."""


def node_element(spec: NodeSpec, params: dict[str, Any], name: str | None, where: str) -> ET.Element:
    """The element of one node (children not included): a built-in's tag and ports, or a custom node.
    `params` are the node's parameters as written (for a SubTree: `ref` and the port arguments)."""
    if spec.type == SUBTREE:
        attrs = {"ID": params["ref"], **({"name": name} if name and name != params["ref"] else {})}
        attrs.update({k: btcpp_values.encode(v) for k, v in params.items() if k not in ("ref", "name")})
        return ET.Element(SUBTREE, attrs)
    if spec.type in bmap.STRUCTURED_TYPES:
        return _structured_element(spec, params, name, where)
    builtin = bmap.builtin_for(spec, params)
    if builtin is None and not bmap.custom_type(spec.type):
        raise NotExpressible(f"{where}: this {spec.type} has no BT.CPP equivalent ({spec.type} is a BT.CPP "
                             "built-in of other ports; a \"{key}\" holds seconds, its port milliseconds)")
    tag = builtin.tag if builtin else spec.type
    attrs = {"name": name} if name else {}
    attrs.update(builtin.constants if builtin else {})
    for pname, value in params.items():
        param = spec.params[pname]
        if pname == "name" or param.type in CHILD_TYPES or (builtin and pname in builtin.fixed):
            continue
        if builtin and pname in builtin.scale:
            value = _scaled(value, builtin.scale[pname], f"{where}: {spec.type} '{pname}'")
        attrs[builtin.ports[pname] if builtin else pname] = btcpp_values.encode(value, param.type)
    return ET.Element(tag, attrs)


def _structured_element(spec: NodeSpec, params: dict[str, Any], name: str | None, where: str) -> ET.Element:
    """A Switch (`params["cases"]`: its labels, in order) as `<SwitchN>`, a TryCatch as `<TryCatch>`."""
    attrs = {"name": name} if name else {}
    if spec.type == bmap.TRY_CATCH:
        return ET.Element(bmap.TRY_CATCH, attrs)
    labels = list(params["cases"])
    tag = f"Switch{len(labels)}"
    if tag not in bmap.SWITCH_TAGS:
        raise NotExpressible(f"{where}: a Switch of {len(labels)} cases (BT.CPP's Switch2..Switch6 take 2 to 6)")
    attrs["variable"] = btcpp_values.encode(params["variable"])
    attrs.update({f"case_{i}": btcpp_values.encode(label, "string") for i, label in enumerate(labels, 1)})
    return ET.Element(tag, attrs)


def _scaled(value: float, scale: int, what: str) -> int:
    scaled = round(value * scale, 6)
    if scaled != int(scaled):
        raise NotExpressible(f"{what} = {value} is not a whole number of milliseconds")
    return int(scaled)


def write_xml(doc: TreeDoc, registry: Registry = REGISTRY, includes: Sequence[str] = ()) -> str:
    """BT.CPP 4 XML of a checked TreeDoc: `<include>` of these paths, the main tree (none for a library of
    subtrees, `root` None), every subtree of the TreeDoc, and the models of the node types they use. Raises NotExpressible naming what BT.CPP cannot
    express."""
    root = ET.Element("root", {"BTCPP_format": FORMAT, **(
        {"main_tree_to_execute": doc.name} if doc.root is not None else {})})
    if doc.name in doc.subtrees:
        raise NotExpressible(f"the tree's name '{doc.name}' is also a subtree's: rename one")
    for path in includes:
        ET.SubElement(root, "include", {"path": path})
    if doc.root is not None:
        ET.SubElement(root, "BehaviorTree", {"ID": doc.name}).append(_decl_element(doc.root))
    for name, definition in doc.subtrees.items():
        ET.SubElement(root, "BehaviorTree", {"ID": name}).append(_decl_element(definition.checked_root))
    used = _types_used([d for d in (doc.root, *(d.root for d in doc.subtrees.values())) if d is not None])
    root.append(tree_nodes_model(registry, doc, types=used))
    return document_text(root)


def _types_used(decls: Iterable[NodeDecl]) -> set[str]:
    types, todo = set(), list(decls)
    while todo:
        decl = todo.pop()
        types.add(decl.type)
        todo += decl.children
    return types


def document_text(root: ET.Element) -> str:
    """An XML document's text, indented, with its declaration."""
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _decl_element(decl: NodeDecl) -> ET.Element:
    params = {"ref": decl.params["ref"], **decl.args} if decl.type == SUBTREE else {**decl.params, **decl.branches}
    given_name = decl.name if decl.type == SUBTREE else decl.params.get("name")
    element = node_element(decl.spec, params, given_name, str(decl.mark))
    for child in decl.children:
        element.append(_decl_element(child))
    if decl.type == "Switch" and "default" not in decl.branches:
        ET.SubElement(element, "AlwaysFailure")  # BT.CPP's Switch has a default child: ours fails without one
    return element


def tree_nodes_model(registry: Registry = REGISTRY, doc: TreeDoc | None = None, types: set[str] | None = None) -> ET.Element:
    """`<TreeNodesModel>`: every registered node type (of `types`, if given) that is not a BT.CPP built-in,
    with its ports, and (given a TreeDoc) the subtrees' ports and the main tree's (the initial blackboard)."""
    model = ET.Element("TreeNodesModel")
    for spec in registry.specs():
        if not bmap.custom_type(spec.type) or spec.kind not in bmap.MODEL_KINDS or (
                types is not None and spec.type not in types):
            continue
        element = ET.SubElement(model, bmap.MODEL_KINDS[spec.kind], {"ID": spec.type})
        for param in spec.params.values():
            if param.name == "name" or param.type in CHILD_TYPES:
                continue
            attrs = {"name": param.name}
            if param.type != "any":
                attrs["type"] = bmap.CPP_TYPES.get(param.type, param.type)
            if param.has_default and param.default is not None:
                attrs["default"] = btcpp_values.encode(param.default, param.type)
            port = ET.SubElement(element, "output_port" if param.direction == "out" else "input_port", attrs)
            port.text = param.doc or None
        if spec.doc:
            _metadata(element, {"description": spec.doc})
    if doc is not None and doc.root is not None:
        _main_model(model, doc)
    elif doc is not None and (doc.blackboard or doc.poses):
        raise NotExpressible("a file without a root tree keeps its blackboard and poses in the model of its "
                             "main tree: give it a root")
    if doc is not None:
        for name, definition in doc.subtrees.items():
            element = ET.SubElement(model, SUBTREE, {"ID": name})
            for declared in definition.ports.values():
                if not declared.required and declared.default is None:
                    continue  # a key callers may remap, not a port BT.CPP's model can declare
                attrs = {"name": declared.name}
                if not declared.required:
                    attrs["default"] = btcpp_values.encode(declared.default)
                if declared.choices:  # not BT.CPP's: read back by bt-runtime, ignored by BT.CPP
                    attrs["choices"] = btcpp_values.encode(list(declared.choices), "array")
                ET.SubElement(element, "inout_port", attrs).text = declared.doc or None
            if definition.description:
                _metadata(element, {"description": definition.description})
    return model


def _main_model(model: ET.Element, doc: TreeDoc) -> None:
    element = ET.SubElement(model, SUBTREE, {"ID": doc.name})
    for key, value in doc.blackboard.items():
        if value is None:
            raise NotExpressible(f"blackboard entry '{key}' is null: BT.CPP has no null value")
        ET.SubElement(element, "inout_port", {"name": key, "default": btcpp_values.encode(value)})
    metadata = {"description": doc.description} if doc.description else {}
    if doc.plugins:
        metadata["plugins"] = ";".join(doc.plugins)
    if doc.poses:
        metadata["poses"] = btcpp_values.encode({name: pose.written for name, pose in doc.poses.items()})
    if doc.setup:  # the cell the task assumes at its start, and below its success checks: not BT.CPP's,
        metadata["setup"] = btcpp_values.encode(doc.setup)  # which ignores metadata
    if doc.expect_data is not None:
        metadata["expect"] = btcpp_values.encode(doc.expect_data)
    if metadata:
        _metadata(element, metadata)


def _metadata(element: ET.Element, fields: dict[str, str]) -> None:
    fields_el = ET.SubElement(element, "MetadataFields")
    for key, value in fields.items():
        ET.SubElement(fields_el, "Metadata", {key: value.strip()})


def node_models_xml(registry: Registry = REGISTRY) -> str:
    """A BT.CPP 4 file holding only the `<TreeNodesModel>` of every registered type (Groot2's palette)."""
    root = ET.Element("root", {"BTCPP_format": FORMAT})
    root.append(tree_nodes_model(registry))
    return document_text(root)
