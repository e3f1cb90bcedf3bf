"""JSON Schema (draft-07, what the YAML language server reads) and the node reference, from the registry."""

from __future__ import annotations

import json
from typing import Any

from ..core.poses import NAME
from ..core.registry import REGISTRY, NodeSpec, Param, Registry
from .treefile import SETUP_STATES, SUBTREE_TYPE, SUPPORTED_VERSIONS

REF_PATTERN = r"^\{(=|/?[A-Za-z_][\w-]*(\.[\w-]+)*)\}$"  # `{=}`: the entry of the parameter's own name
POSE_NAME_PATTERN = NAME.pattern
_BASIC = {"string": "string", "integer": "integer", "number": "number", "boolean": "boolean",
          "array": "array", "object": "object"}


def _param_schema(param: Param) -> dict[str, Any]:
    ref = {"$ref": "#/definitions/ref"}
    if param.direction == "out":
        schema: dict[str, Any] = dict(ref)
    elif param.type == "node":
        schema = {"$ref": "#/definitions/node"}
    elif param.type == "nodes":
        schema = {"type": "array", "minItems": 1, "items": {"$ref": "#/definitions/node"}}
    elif param.type == "cases":
        schema = {"type": "object", "minProperties": 1, "additionalProperties": {"$ref": "#/definitions/node"}}
    elif param.type == "any":
        schema = {}
    else:
        value: dict[str, Any] = {"$ref": "#/definitions/pose"} if param.type == "pose" else {"type": _BASIC[param.type]}
        for bound in ("minimum", "exclusive_minimum", "maximum"):
            if getattr(param, bound) is not None:
                value["exclusiveMinimum" if bound == "exclusive_minimum" else bound] = getattr(param, bound)
        if param.choices:
            value["enum"] = list(param.choices)
        schema = {"anyOf": [value, ref]} if param.ref else value
    if param.doc:
        schema["description"] = param.doc
    if param.has_default and param.default is not None:
        schema["default"] = param.default
    return schema


def _node_schema(spec: NodeSpec) -> dict[str, Any]:
    body: dict[str, Any] = {
        "type": ["object", "null"],
        "properties": {name: _param_schema(p) for name, p in spec.params.items()},
        "additionalProperties": spec.type == SUBTREE_TYPE,  # a SubTree's ports are further parameters
    }
    required = [p.name for p in spec.params.values() if p.required]
    if required:
        body["type"] = "object"
        body["required"] = required
    return {"type": "object", "description": spec.doc, "properties": {spec.type: body},
            "required": [spec.type], "additionalProperties": False}


def json_schema(registry: Registry = REGISTRY) -> dict[str, Any]:
    """The schema of tree files for the node types registered now (load plugins first)."""
    definitions: dict[str, Any] = {
        "ref": {"type": "string", "pattern": REF_PATTERN,
                "description": "a blackboard entry, \"{key}\" (\"{=}\": the parameter's own name)"},
        "pose_mapping": {
            "type": "object", "required": ["position"], "additionalProperties": False,
            "not": {"required": ["orientation", "rpy_deg"]}, "properties": {
                "position": _numbers(3, "[x, y, z], m, base frame"),
                "orientation": _numbers(4, "[qx, qy, qz, qw], a unit quaternion"),
                "rpy_deg": _numbers(3, "[roll, pitch, yaw], degrees, extrinsic x-y-z (the xArm's convention)"),
                "frame": {"type": "string"}}},
        "pose": {"anyOf": [{"$ref": "#/definitions/pose_mapping"},
                           _numbers(7, "[x, y, z, qx, qy, qz, qw]"),
                           {"type": "string", "pattern": POSE_NAME_PATTERN, "description": "a name from `poses:`"}]},
    }
    bare = []
    variants = []
    for spec in registry.specs():
        for name in (spec.type, *spec.aliases):
            aliased = NodeSpec(name, spec.kind, spec.factory, spec.params, spec.doc)
            definitions[f"node_{name}"] = _node_schema(aliased)
            variants.append({"$ref": f"#/definitions/node_{name}"})
            if not any(p.required for p in spec.params.values()):
                bare.append(name)
    definitions["node"] = {"anyOf": [{"type": "string", "enum": sorted(bare)}, *variants]}
    predicate = {"oneOf": [{"type": "string"}, {"type": "object", "minProperties": 1, "maxProperties": 1,
                                                 "propertyNames": {"not": {"const": "each"}},
                                                 "additionalProperties": {"type": ["object", "null"]}}]}
    definitions["predicate"] = predicate
    definitions["expect"] = {
        "type": "object", "minProperties": 1,
        "description": "success of the task, by subtask: predicates on the world that the evaluator checks",
        "additionalProperties": {"type": "array", "minItems": 1, "items": {"anyOf": [
            {"type": "object", "required": ["each"], "additionalProperties": False, "properties": {"each": {
                "type": "object", "required": ["items", "as", "expect"], "additionalProperties": False,
                "properties": {"items": {"anyOf": [{"type": "array"}, {"$ref": "#/definitions/ref"}]},
                               "as": {"type": "string"}, "expect": {"$ref": "#/definitions/predicate"}}}}},
            {"$ref": "#/definitions/predicate"}]}}}
    port = {"type": ["object", "null"], "additionalProperties": False,
            "properties": {"required": {"type": "boolean"}, "default": {}, "doc": {"type": "string"},
                           "choices": {"type": "array", "minItems": 1, "description": "the values allowed"}}}
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": f"bt_runtime task tree, format version {SUPPORTED_VERSIONS[-1]}",
        "type": "object",
        "required": ["version", "root"],
        "additionalProperties": False,
        "properties": {
            "version": {"enum": list(SUPPORTED_VERSIONS)},
            "name": {"type": "string"},
            "description": {"type": "string"},
            "plugins": {"type": "array", "items": {"type": "string"}},
            "include": {"type": "array", "items": {"type": "string"}},
            "blackboard": {"type": ["object", "null"]},
            "poses": {"type": "object", "description": "named poses, usable by name in every pose parameter",
                      "propertyNames": {"pattern": POSE_NAME_PATTERN},
                      "additionalProperties": {"anyOf": [
                          {"$ref": "#/definitions/pose_mapping"},
                          {"type": "object", "required": ["place"], "additionalProperties": False,
                           "properties": {"place": {"type": "string", "pattern": POSE_NAME_PATTERN,
                                                    "description": "the cell's place of this name"}}}]}},
            "setup": {"type": "object", "minProperties": 1, "additionalProperties": False,
                      "description": "the cell as the task assumes it at its start: state -> objects",
                      "properties": {state: {"type": "array", "minItems": 1, "items": {"type": "string", "minLength": 1}}
                                     for state in SETUP_STATES}},
            "expect": {"$ref": "#/definitions/expect"},
            "root": {"$ref": "#/definitions/node"},
            "subtrees": {"type": "object", "additionalProperties": {
                "type": "object", "required": ["root"], "additionalProperties": False,
                "properties": {"description": {"type": "string"},
                               "ports": {"type": ["object", "null"], "additionalProperties": port},
                               "root": {"$ref": "#/definitions/node"}}}},
        },
        "definitions": definitions,
    }


def _numbers(n: int, description: str) -> dict[str, Any]:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n, "description": description}


def node_reference(registry: Registry = REGISTRY, markdown: bool = False) -> str:
    """The node reference: every type with its kind, one-line doc and parameters."""
    out = ["# Node reference", "", "Generated from the registry by `bt-runtime nodes --format markdown`.", ""] \
        if markdown else []
    for spec in registry.specs():
        aliases = f" (alias {', '.join(spec.aliases)})" if spec.aliases else ""
        params = [p for p in spec.params.values() if p.name != "name"]
        if markdown:
            out += [f"## `{spec.type}`{aliases}", "", f"*{spec.kind}* from `{spec.module}`. {spec.doc}", ""]
            if params:
                out += ["| parameter | type | in/out | required | default | description |",
                        "| --- | --- | --- | --- | --- | --- |"]
                out += [f"| `{p.name}` | {_type_text(p)} | {p.direction} | {'yes' if p.required else 'no'} | "
                        f"{_default_text(p)} | {p.doc} |" for p in params]
                out.append("")
        else:
            out.append(f"{spec.type}{aliases}  [{spec.kind}]  {spec.doc}")
            out += [f"    {p.name}: {_type_text(p)}{' (output)' if p.direction == 'out' else ''}"
                    f"{', required' if p.required else ''}{', default ' + _default_text(p) if p.has_default else ''}"
                    f"  {p.doc}" for p in params]
    return "\n".join(out).rstrip() + "\n"


def _type_text(p: Param) -> str:
    text = {"node": "node", "nodes": "list of nodes", "cases": "mapping case: node"}.get(p.type, p.type)
    if p.choices:
        text += " (" + " | ".join(map(str, p.choices)) + ")"
    if p.minimum is not None and p.maximum is not None:
        return f"{text} {p.minimum:g}..{p.maximum:g}"
    for bound, sign in (("minimum", ">="), ("exclusive_minimum", ">"), ("maximum", "<=")):
        if getattr(p, bound) is not None:
            text += f" {sign} {getattr(p, bound):g}"
    return text


def _default_text(p: Param) -> str:
    return json.dumps(p.default) if p.has_default else ""
