"""`bt-runtime convert`: a checked tree (YAML or BT.CPP 4 XML) written as the other format, file for file.

What is written is the file's own content: its root, the subtrees it defines, its blackboard, poses and
`setup:` and `expect:` (in XML `<Metadata setup="json:..."/>` and `expect=` of the main tree's model, which BT.CPP ignores). Its
includes stay includes, their suffix the target format's (`include: [common.yaml]` is `<include
path="common.xml"/>` and back): `converted_includes` converts the included files too, to write beside it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

from ..tree import btcpp_xml, yamlsource
from ..tree.treefile import SUBTREE_TYPE, NodeDecl, TreeDoc
from ..util.errors import UserError
from .btcpp_write import NotExpressible, write_xml

SUFFIXES = {"xml": ".xml", "yaml": ".yaml"}


def own_part(doc: TreeDoc, library: Path | None = None) -> TreeDoc:
    """The tree as its own file holds it, without what its includes define (subtrees, entries, poses); or
    the part that `library`, a file it includes without a root of its own, defines (no root then)."""
    file = str(library or doc.path)
    own = replace(doc, subtrees={n: d for n, d in doc.subtrees.items() if d.mark.file == file},
                  blackboard={k: v for k, v in doc.blackboard.items()
                              if doc.blackboard_marks.get(k, "").startswith(f"{file}:")},
                  poses={n: p for n, p in doc.poses.items() if p.mark.file == file})
    return own if library is None else replace(own, path=library, name=library.stem, description="", plugins=[],
                                               root=None, expect_data=None, setup={})


def _data(path: Path) -> Any:
    if path.suffix.lower() == ".xml":
        return btcpp_xml.load(path, main=False)[0]
    return yamlsource.load(path)[0]


def includes(doc: TreeDoc) -> list[str]:
    """The file's `include:` list as written (the checked TreeDoc merges what they define)."""
    data = _data(doc.path)
    return list(data.get("include") or []) if isinstance(data, dict) else []


def has_root(path: Path) -> bool:
    """Whether an included file is a tree of its own (YAML `root:`, XML `main_tree_to_execute`), or only
    a library of subtrees (every `<BehaviorTree>` of an included XML file is a subtree, as in BT.CPP)."""
    if path.suffix.lower() == ".xml":
        root, _ = btcpp_xml.parse(path, str(path))
        return root is not None and "main_tree_to_execute" in root.attrs
    data = _data(path)
    return isinstance(data, dict) and "root" in data


def converted_include(path: str, to: str) -> str:
    """An include path as the converted file names it: the target format's suffix."""
    return str(Path(path).with_suffix(SUFFIXES[to]))


def tree_data(doc: TreeDoc, included: Sequence[str] = ()) -> dict[str, Any]:
    """The tree-file data (format version 1) of a checked tree, with these includes."""
    data: dict[str, Any] = {"version": 1, **({"name": doc.name} if doc.root is not None else {})}
    if doc.description:
        data["description"] = doc.description
    if doc.plugins:
        data["plugins"] = list(doc.plugins)
    if included:
        data["include"] = list(included)
    if doc.blackboard:
        data["blackboard"] = dict(doc.blackboard)
    if doc.poses:
        data["poses"] = {name: pose.written for name, pose in doc.poses.items()}
    if doc.setup:
        data["setup"] = {state: list(names) for state, names in doc.setup.items()}
    if doc.expect_data is not None:
        data["expect"] = doc.expect_data
    if doc.root is not None:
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
        body["root"] = node_data(definition.checked_root)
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


def convert(doc: TreeDoc, to: str, library: Path | None = None) -> str:
    """The tree's own file (or the part of `library`, see `own_part`) as `xml` or `yaml` text, its includes
    renamed to the target format's suffix; raises UserError naming what the target cannot express."""
    own = own_part(doc, library)
    included = [converted_include(p, to) for p in includes(own)]
    if to == "yaml":
        return yaml.safe_dump(tree_data(own, included), sort_keys=False, allow_unicode=True, width=110,
                              default_flow_style=None)
    try:
        return write_xml(own, includes=included)
    except NotExpressible as exc:
        raise UserError(f"{own.path}: cannot be written as BT.CPP XML: {exc}") from None


def converted_includes(doc: TreeDoc, to: str, out: Path, read: Callable[[str], TreeDoc]
                       ) -> list[tuple[Path, str]]:
    """Every file the tree includes (and they include) converted, with where it goes: its include path,
    renamed, from the folder of `out` (the tree's own converted file). A file with a root of its own is
    read as a tree with `read`; a library of subtrees is the part of the tree that it defines. Raises
    UserError for an include outside that folder, or a target that is a source of the tree or an existing
    file of other content (an included file is not overwritten unasked)."""
    sources = {Path(f).resolve() for f in doc.files}
    written: list[tuple[Path, str]] = []
    todo, seen = [(doc, doc.path, out)], {doc.path.resolve()}
    while todo:
        context, including, target = todo.pop(0)
        for path in includes(replace(context, path=including)):
            source = including.parent / path
            if source.resolve() in seen:
                continue
            seen.add(source.resolve())
            place = target.parent / converted_include(path, to)
            if not place.resolve().is_relative_to(out.parent.resolve()):
                raise UserError(f"{including}: include '{path}' lies outside the folder of {out}: "
                                "convert that file on its own")
            if place.resolve() in sources:
                raise UserError(f"{including}: converting include '{path}' to {place} would overwrite "
                                "a file of the tree: write elsewhere with --out")
            part = read(str(source)) if has_root(source) else context
            text = convert(part, to, library=None if part is not context else source)
            if place.exists() and (not place.is_file() or place.read_text(encoding="utf-8", errors="replace") != text):
                raise UserError(f"{including}: converting include '{path}' would overwrite {place}, which "
                                "holds something else: remove it or write elsewhere with --out")
            written.append((place, text))
            todo.append((part, source, place))
    return written
