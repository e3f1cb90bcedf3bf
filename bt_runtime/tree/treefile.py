"""Reading a tree file (format version 1, see tree-format.md) into a checked `TreeDoc`.

Everything is checked before anything is built, and every problem found is reported in one pass as
`FILE:LINE:COLUMN: message` (a `TreeError`): YAML syntax, duplicate keys, version, includes, plugins,
unknown node types, parameters, subtrees, ports and pose names (with "did you mean" hints), value types,
port choices, missing required parameters and ports, empty children and recursive subtrees.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.blackboard import compile_value, has_refs, parse_ref
from ..core.poses import PLACE, canonical, place_problem, pose_problem
from ..core.registry import REGISTRY, NodeSpec, Registry, did_you_mean
from ..core.validate import case_text, choice_problem, type_problem, unknown_param_message
from ..util.errors import TreeError
from . import btcpp_xml, yamlsource
from .yamlsource import Mark, Marks

log = logging.getLogger("bt_runtime.tree.treefile")
_warned: set[str] = set()

SUPPORTED_VERSIONS = (1, 2)  # 2 is 1 with one change: Fallback remembers its running child by default
FALLBACK_MEMORY_VERSION = 2
_VERSIONS = " or ".join(map(str, SUPPORTED_VERSIONS))
TOP_KEYS = ("version", "name", "description", "plugins", "include", "blackboard", "poses", "setup", "expect",
            "root", "subtrees")
# `setup:` is the cell as the task assumes it at its start: state -> the objects in it (the backend arranges
# it, e.g. the simulated cell, or the run prints it for the person to check); like `root`, an included
# file's is read only when that file runs as the main tree
SETUP_STATES = ("open", "closed")
SUBTREE_KEYS = ("description", "ports", "root")
PORT_KEYS = ("required", "default", "choices", "doc")
SUBTREE_TYPE = "SubTree"
AUTOREMAP = "_autoremap"  # a SubTree's switch (BT.CPP's name): bind the ports it is not given by name
SAME_NAME = "{=}"  # an argument that is the entry of the parameter's or port's own name (BT.CPP's `{=}`)
EACH_KEYS = ("items", "as", "expect")


@dataclass
class NodeDecl:
    """One node of a file, checked against its spec. `args` are a SubTree's port arguments; `branches`
    holds the children as written, by parameter: a node (`child`), a list (`children`) or a mapping of
    labels (`cases`); `children` is the same nodes in one list, in the order of `spec.child_params`."""

    spec: NodeSpec
    name: str
    params: dict[str, Any]
    children: list[NodeDecl]
    mark: Mark
    args: dict[str, Any] = field(default_factory=dict)
    branches: dict[str, Any] = field(default_factory=dict)

    @property
    def type(self) -> str:
        return self.spec.type


@dataclass
class Port:
    name: str
    required: bool = False
    default: Any = None
    doc: str = ""
    choices: tuple[Any, ...] = ()
    mark: str = ""  # FILE:LINE:COLUMN of the default


@dataclass
class PoseDef:
    """A named pose of the `poses:` section: as written, and as nodes read it (`orientation` xyzw)."""

    name: str
    written: dict[str, Any]
    value: dict[str, Any]
    mark: Mark


@dataclass
class SubtreeDef:
    name: str
    ports: dict[str, Port]
    root: NodeDecl | None  # None while the file is read, or when it gives none (a problem then)
    mark: Mark
    description: str = ""

    @property
    def checked_root(self) -> NodeDecl:
        """The root, which every subtree of a checked file has."""
        if self.root is None:
            raise TreeError([f"{self.mark}: subtree '{self.name}' has no root"])
        return self.root


@dataclass
class Expectation:
    """One predicate of a tree's `expect:` section, unevaluated: `predicate` with `args` (values may be
    `{key}` references) under `subtask`; `each` = (items, name) repeats it per item with `{name}` bound."""

    subtask: str
    predicate: str
    args: dict[str, Any]
    mark: Mark
    each: tuple[Any, str] | None = None


@dataclass
class TreeDoc:
    """A checked tree file with the subtrees of its includes."""

    path: Path
    name: str
    description: str
    blackboard: dict[str, Any]
    root: NodeDecl | None  # None only for the part a library file defines (convert.own_part)
    subtrees: dict[str, SubtreeDef]
    files: list[str]
    plugins: list[str] = field(default_factory=list)
    poses: dict[str, PoseDef] = field(default_factory=dict)
    expect: list[Expectation] | None = None  # None: the file has no `expect:` section
    expect_data: dict[str, Any] | None = None  # the section as written (for convert)
    setup: dict[str, list[str]] = field(default_factory=dict)  # state -> objects the task assumes in it at its start
    blackboard_marks: dict[str, str] = field(default_factory=dict)  # key -> FILE:LINE:COLUMN of its default
    warnings: list[str] = field(default_factory=list)  # FILE:LINE:COLUMN: warning: ... (logged by read_tree)


def read_tree(path: str | Path, registry: Registry = REGISTRY, *, include_dirs: Sequence[str | Path] = (),
              plugins: bool = True) -> TreeDoc:
    """Read and check a tree file and its includes; raise TreeError listing every problem.

    Includes must lie in the main file's folder (or below it) or in one of `include_dirs`. A tree's
    `plugins:` are Python modules, that is code: with `plugins=False` they are not imported but reported.
    The `blackboard:` defaults are checked against the parameters that read them (`loader.check_entries`)."""
    path = Path(path)
    roots = [path.resolve().parent, *(Path(d).resolve() for d in include_dirs)]
    reader = _Reader(registry, roots, plugins)
    doc = reader.read_main(path)
    if reader.problems or doc is None:  # no doc without a problem: a missing root is one
        raise TreeError(_sorted(reader.problems) or [f"{path}:1:1: the file gives no tree"])
    from .loader import check_entries  # last: which entries each node reads is known from the built tree

    check_entries(doc, {})
    for warning in doc.warnings:
        if warning not in _warned:  # once per process: commands that read a file again say nothing new
            _warned.add(warning)
            log.warning(warning)
    return doc


def _sorted(problems: list[str]) -> list[str]:
    def key(p: str) -> tuple[str, int, int]:
        file, _, rest = p.partition(":")
        line, _, rest = rest.partition(":")
        col, _, _ = rest.partition(":")
        return (file, int(line) if line.isdigit() else 0, int(col) if col.isdigit() else 0)
    unique = list(dict.fromkeys(problems))
    return sorted(unique, key=key)


class _Reader:
    def __init__(self, registry: Registry, include_roots: list[Path], plugins: bool):
        self.registry = registry
        self.include_roots = include_roots
        self.import_plugins = plugins
        self.problems: list[str] = []
        self.subtrees: dict[str, SubtreeDef] = {}
        self.subtree_files: dict[str, str] = {}
        self.pending_refs: list[tuple[NodeDecl, dict[Any, Any], Marks, str | None]] = []  # ..., the caller (see _caller_names)
        self.caller: str | None = None  # the subtree being read; None: the main file's root
        self.versions: dict[str, int] = {}  # file -> its format version
        self.warnings: list[str] = []
        self.main_root: NodeDecl | None = None  # the main file's root, `blackboard:` and `expect:`
        self.main_blackboard: dict[str, Any] = {}
        self.expect: list[Expectation] = []
        self.poses: dict[str, PoseDef] = {}
        self.pending_poses: list[tuple[str, Mark, str]] = []  # (name, where, node type) of pose names used
        self.ports: dict[str, Port] = {}  # the ports of the subtree being read
        self.included_blackboard: dict[str, Any] = {}
        self.blackboard_files: dict[str, str] = {}
        self.files: list[str] = []
        self._reading: list[Path] = []
        self.plugin_warnings = registry.load_entry_points()

    # -- files ---------------------------------------------------------------------------------------
    def read_main(self, path: Path) -> TreeDoc | None:
        data, marks = self._read_file(path, str(path), main=True)
        root_decl, expect = None, None
        if isinstance(data, dict) and "root" in data:
            root_decl = self._node(data["root"], data, "root", marks)
        if isinstance(data, dict) and data.get("expect") is not None:
            expect = self._expect(data["expect"], data, marks)
        setup = self._setup(data, marks) if isinstance(data, dict) and "setup" in data else {}
        self.main_root, self.expect = root_decl, expect or []
        entries = data.get("blackboard") if isinstance(data, dict) else None
        self.main_blackboard = entries if isinstance(entries, dict) else {}
        self._check_subtree_refs()
        self._check_pose_refs()
        self._check_recursion()
        if self.problems or root_decl is None:
            return None
        entries = data.get("blackboard") or {}
        return TreeDoc(
            path=path, name=str(data.get("name") or path.stem), description=str(data.get("description") or ""),
            blackboard={**self.included_blackboard, **entries}, root=root_decl,
            subtrees=self.subtrees, files=self.files, plugins=list(data.get("plugins") or []), poses=self.poses,
            expect=expect, expect_data=data["expect"] if expect is not None else None, setup=setup,
            blackboard_marks={**self.blackboard_files, **{k: str(marks.key(entries, k)) for k in entries}},
            warnings=self.warnings,
        )

    def _read_file(self, path: Path, display: str, main: bool) -> tuple[Any, Marks]:
        resolved = path.resolve()
        self._reading.append(resolved)
        self.files.append(display)
        if path.suffix.lower() == ".xml":  # BehaviorTree.CPP 4 XML, read as the same data (btcpp_xml)
            data, marks, problems = btcpp_xml.load(path, display, self.registry, main)
        else:
            data, marks, problems = yamlsource.load(path, display)
        self.problems += problems
        if not main and data is not None and not (isinstance(data, dict) and "version" in data):
            # not a tree file: one message that quotes none of its content (it may be any readable file)
            self._err(Mark(display, 1, 1), "not a tree file (an included file is a mapping with 'version')")
        elif isinstance(data, dict):
            self._check_top(data, marks, main)
        elif data is not None or not problems:  # (None with problems: a syntax error, already reported)
            self._err(Mark(display, 1, 1), "a tree file must be a mapping with at least 'version' and 'root'")
        self._reading.pop()
        return data, marks

    def _check_top(self, data: dict[Any, Any], marks: Marks, main: bool) -> None:
        for key in data:
            if key not in TOP_KEYS:
                self._err(marks.key(data, key), f"unknown top-level key '{key}'{did_you_mean(str(key), TOP_KEYS)}")
        version = data.get("version")
        if "version" not in data:
            self._err(marks.of(data), f"missing 'version' (this runtime reads version {_VERSIONS})")
        elif version not in SUPPORTED_VERSIONS or isinstance(version, bool):
            self._err(marks.value(data, "version"), f"unsupported version {version!r} (this runtime reads version "
                      f"{_VERSIONS})")
        else:
            self.versions[marks.file] = version
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                self._err(marks.value(data, key), f"'{key}' must be a string")
        if main and "root" not in data:
            self._err(marks.of(data), "missing 'root' (the tree's root node)")
        if not main and "expect" in data:
            self._err(marks.key(data, "expect"), "'expect' belongs in the main tree file, not in an included one")
        plugins = self._string_list(data, "plugins", marks)
        for i, module in plugins:
            if not self.import_plugins:
                self._err(marks.value(data["plugins"], i), f"plugin '{module}' not imported: plugins are Python "
                          "code, imported only when asked for (validate --allow-plugins)")
                continue
            try:
                self.registry.load_plugin(module)
            except Exception as exc:  # any import-time error of a user's plugin is a problem to report
                self._err(marks.value(data["plugins"], i), f"cannot import plugin '{module}': {exc}")
        for i, inc in self._string_list(data, "include", marks):
            self._include(Path(marks.file).parent / inc, marks.value(data["include"], i))
        if "blackboard" in data and not isinstance(data["blackboard"], (dict, type(None))):
            self._err(marks.value(data, "blackboard"), "'blackboard' must be a mapping of initial entries")
        else:
            for key in data.get("blackboard") or {}:
                if not (isinstance(key, str) and parse_ref(f"{{{key}}}") and "." not in key):
                    self._err(marks.key(data["blackboard"], key), f"blackboard entry {key!r} must be a name "
                              "(a letter or _, then letters, digits, _ and -), as \"{key}\" reads it")
            if not main:
                self._included_blackboard(data.get("blackboard") or {}, marks)
        self._poses(data, marks)
        subtrees = data.get("subtrees")
        if subtrees is None:
            return
        if not isinstance(subtrees, dict):
            self._err(marks.value(data, "subtrees"), "'subtrees' must be a mapping of name: {ports, root}")
            return
        for name, body in subtrees.items():
            self._subtree(str(name), body, subtrees, marks)

    def _string_list(self, data: dict[Any, Any], key: str, marks: Marks) -> list[tuple[int, str]]:
        value = data.get(key)
        if value is None:
            return []
        if not isinstance(value, list):
            self._err(marks.value(data, key), f"'{key}' must be a list of strings")
            return []
        good = []
        for i, item in enumerate(value):
            if isinstance(item, str):
                good.append((i, item))
            else:
                self._err(marks.value(value, i), f"'{key}' entries must be strings")
        return good

    def _included_blackboard(self, entries: dict[Any, Any], marks: Marks) -> None:
        """An included file's entries are initial entries too (the including file's override them)."""
        for key, value in entries.items():
            if key in self.included_blackboard:
                self._err(marks.key(entries, key), f"blackboard entry '{key}' is already set by "
                          f"{self.blackboard_files[key]}")
                continue
            self.included_blackboard[key] = value
            self.blackboard_files[key] = str(marks.key(entries, key))

    def _poses(self, data: dict[Any, Any], marks: Marks) -> None:
        raw = data.get("poses")
        if raw is None:
            return
        if not isinstance(raw, dict):
            self._err(marks.value(data, "poses"), "'poses' must be a mapping of name: {position, rpy_deg | orientation}")
            return
        for name, written in raw.items():
            mark = marks.key(raw, name)
            if not isinstance(name, str) or pose_problem(name) is not None:
                self._err(mark, f"pose name {name!r} must be a word (letters, digits, _ and -)")
            elif name in self.poses:
                self._err(mark, f"pose '{name}' is already defined at {self.poses[name].mark}")
            elif (problem := (place_problem(written) if PLACE in written else pose_problem(written, names=False))
                  if isinstance(written, dict)
                  else "must be a mapping {position, rpy_deg | orientation} or {place: NAME}") is not None:
                self._err(marks.value(raw, name), f"pose '{name}': {problem}")
            else:
                self.poses[name] = PoseDef(name, written, canonical(written), mark)

    def _include(self, path: Path, mark: Mark) -> None:
        resolved = path.resolve()
        if not any(resolved.is_relative_to(root) for root in self.include_roots):
            self._err(mark, f"included file '{path}' is outside the tree's folder {self.include_roots[0]}; "
                      "name its folder with --include-dir to allow it")
            return
        if resolved in self._reading:
            self._err(mark, f"include cycle: '{path}' is already being read")
            return
        if str(path) in self.files or any(Path(f).resolve() == resolved for f in self.files):
            return  # included twice through different files: read once
        if not path.is_file():
            self._err(mark, f"included file '{path}' not found")
            return
        self._read_file(path, str(path), main=False)

    # -- subtrees ------------------------------------------------------------------------------------
    def _subtree(self, name: str, body: Any, container: dict[Any, Any], marks: Marks) -> None:
        mark = marks.key(container, name)
        if name in self.subtrees:
            self._err(mark, f"subtree '{name}' is already defined in {self.subtree_files[name]}")
            return
        if not isinstance(body, dict):
            self._err(marks.value(container, name), f"subtree '{name}' must be a mapping with 'root' (and 'ports')")
            return
        for key in body:
            if key not in SUBTREE_KEYS:
                self._err(marks.key(body, key), f"unknown key '{key}' in subtree '{name}'{did_you_mean(str(key), SUBTREE_KEYS)}")
        ports = self._ports(name, body, marks)
        definition = SubtreeDef(name, ports, None, mark, str(body.get("description") or ""))
        self.subtrees[name] = definition
        self.subtree_files[name] = f"{mark}"
        if "root" not in body:
            self._err(mark, f"subtree '{name}' has no 'root'")
        else:
            self.ports, self.caller = ports, name
            definition.root = self._node(body["root"], body, "root", marks)
            self.ports, self.caller = {}, None

    def _ports(self, name: str, body: dict[Any, Any], marks: Marks) -> dict[str, Port]:
        raw = body.get("ports") or {}
        if not isinstance(raw, dict):
            self._err(marks.value(body, "ports"), f"'ports' of subtree '{name}' must be a mapping")
            return {}
        ports = {}
        for port_name, spec in raw.items():
            spec = {} if spec is None else spec
            if port_name == AUTOREMAP:
                self._err(marks.key(raw, port_name), f"'{AUTOREMAP}' is not a port name: a SubTree call's "
                          f"'{AUTOREMAP}: true' binds the ports it is not given to the caller's entries")
                continue
            if not isinstance(spec, dict):
                self._err(marks.value(raw, port_name), f"port '{port_name}' must be a mapping like {{required: true}} "
                          "or {default: value}")
                continue
            for key in spec:
                if key not in PORT_KEYS:
                    self._err(marks.key(spec, key), f"unknown key '{key}' in port '{port_name}'{did_you_mean(str(key), PORT_KEYS)}")
            required = spec.get("required", False)
            if not isinstance(required, bool):
                self._err(marks.value(spec, "required"), f"'required' of port '{port_name}' must be true or false")
            if required and "default" in spec:
                self._err(marks.key(spec, "default"), f"port '{port_name}' is required and cannot have a default")
            choices = self._choices(name, str(port_name), spec, marks)
            ports[str(port_name)] = Port(str(port_name), required is True, spec.get("default"), str(spec.get("doc", "")),
                                         choices, str(marks.value(spec, "default")))
        return ports

    def _choices(self, subtree: str, port: str, spec: dict[Any, Any], marks: Marks) -> tuple[Any, ...]:
        choices = spec.get("choices")
        if choices is None:
            return ()
        if not (isinstance(choices, list) and choices
                and all(isinstance(c, (str, int, float, bool)) for c in choices)):
            self._err(marks.value(spec, "choices"), f"'choices' of port '{port}' must be a list of values")
            return ()
        if "default" in spec and _literal(spec["default"]):
            problem = choice_problem(port, spec["default"], choices)
            if problem:
                self._err(marks.value(spec, "default"), f"subtree '{subtree}': default of port {problem}")
        return tuple(choices)

    # -- nodes ---------------------------------------------------------------------------------------
    def _node(self, raw: Any, container: Any, key: Any, marks: Marks) -> NodeDecl | None:
        mark = marks.value(container, key)
        body: Any
        if isinstance(raw, str):
            type_name, body = raw, {}
        elif isinstance(raw, dict) and len(raw) == 1:
            type_name, body = next(iter(raw.items()))
            mark = marks.key(raw, type_name)
            if body is None:
                body = {}
            if not isinstance(body, dict):
                self._err(marks.value(raw, type_name), f"the parameters of {type_name} must be a mapping")
                return None
        elif isinstance(raw, dict):
            found = ", ".join(map(str, raw)) or "none"
            self._err(mark, f"a node is a mapping with exactly one key, the node type (found: {found})")
            return None
        else:
            self._err(mark, "expected a node: a node type, or a mapping {NodeType: {parameters}}")
            return None
        spec = self.registry.get(str(type_name))
        if spec is None:
            self._err(mark, self._unknown_type(str(type_name)))
            for child_key in ("children", "child"):  # still check what lies below, for a one-pass report
                self._children(body.get(child_key), body, child_key, marks, many=child_key == "children")
            return None
        if spec.type == SUBTREE_TYPE:
            return self._subtree_node(spec, body, mark, marks)
        params: dict[str, Any] = {}
        branches: dict[str, Any] = {}
        for pname, value in body.items():
            value = "{" + str(pname) + "}" if value == SAME_NAME else value
            param = spec.params.get(pname)
            if param is None:
                self._err(marks.key(body, pname), unknown_param_message(spec, pname))
            elif param.type == "cases":
                branches[pname] = self._cases(value, body, pname, marks)
                self._check_cases(spec, body, pname, marks)
            elif param.type in ("node", "nodes"):
                nodes = self._children(value, body, pname, marks, many=param.type == "nodes")
                branches[pname] = nodes if param.type == "nodes" else next(iter(nodes), None)
            else:
                problem = type_problem(param, value)
                if problem:
                    self._err(marks.value(body, pname), f"{spec.type}: {problem}")
                elif param.type == "pose" and isinstance(value, str) and not has_refs(value):
                    self.pending_poses.append((value, marks.value(body, pname), spec.type))
                params[pname] = value
        for param in spec.params.values():
            if param.required and param.name not in body:
                self._err(mark, f"{spec.type}: missing required parameter '{param.name}'")
        for problem in spec.check(body) if spec.check else ():
            self._err(mark, f"{spec.type}: {problem}")
        if spec.type == "Fallback" and "memory" not in body:
            self._fallback_memory(params, mark)
        given = body.get("name")
        name = given if isinstance(given, str) else spec.type
        branches = {p.name: branches[p.name] for p in spec.child_params if branches.get(p.name) is not None}
        return NodeDecl(spec, name, params, _flatten(branches), mark, branches=branches)

    def _cases(self, value: Any, body: dict[Any, Any], key: str, marks: Marks) -> dict[str, NodeDecl]:
        if not isinstance(value, dict) or not value:
            self._err(marks.value(body, key), f"'{key}' must be a mapping of case value: node (at least one)")
            return {}
        cases = {case_text(label): self._node(node, value, label, marks) for label, node in value.items()}
        return {label: node for label, node in cases.items() if node is not None}

    def _children(self, value: Any, body: dict[Any, Any], key: str, marks: Marks, many: bool) -> list[NodeDecl]:
        if value is None and key not in body:
            return []
        if not many:
            node = self._node(value, body, key, marks)
            return [node] if node else []
        if not isinstance(value, list):
            self._err(marks.value(body, key), f"'{key}' must be a list of nodes")
            return []
        if not value:
            self._err(marks.value(body, key), f"'{key}' is empty: a composite needs at least one child")
        nodes = [self._node(item, value, i, marks) for i, item in enumerate(value)]
        return [n for n in nodes if n is not None]

    def _check_cases(self, spec: NodeSpec, body: dict[Any, Any], key: str, marks: Marks) -> None:
        """A Switch on a port with `choices`: every case is a choice, every choice has a case (or a default)."""
        ref = parse_ref(body["variable"]) if isinstance(body.get("variable"), str) else None
        port = self.ports.get(ref.name) if ref is not None and not ref.path else None
        if port is None or not port.choices or not isinstance(body[key], dict):
            return
        choices = {case_text(c): c for c in port.choices}
        for label in body[key]:
            if case_text(label) not in choices:
                self._err(marks.key(body[key], label), f"{spec.type}: case '{label}' is not one of port '{port.name}''s "
                          f"choices{did_you_mean(case_text(label), choices)}")
        missing = [text for text in choices if text not in map(case_text, body[key])]
        if missing and "default" not in body:
            self._err(marks.key(body, key), f"{spec.type}: no case for {', '.join(map(repr, missing))} of port "
                      f"'{port.name}''s choices, and no default")

    def _subtree_node(self, spec: NodeSpec, body: dict[Any, Any], mark: Mark, marks: Marks) -> NodeDecl | None:
        ref = body.get("ref")
        if "ref" not in body:
            self._err(mark, "SubTree: missing required parameter 'ref' (the subtree's name)")
            return None
        if not isinstance(ref, str):
            self._err(marks.value(body, "ref"), "SubTree: 'ref' must be the name of a subtree")
            return None
        given = body.get("name")
        name = given if isinstance(given, str) else ref
        args = {k: "{" + str(k) + "}" if v == SAME_NAME else v for k, v in body.items()
                if k not in ("ref", "name", AUTOREMAP)}
        if body.get(AUTOREMAP, False) not in (True, False):
            self._err(marks.value(body, AUTOREMAP), f"SubTree: '{AUTOREMAP}' must be true or false")
        decl = NodeDecl(spec, name, {"ref": ref}, [], mark, args)
        self.pending_refs.append((decl, body, marks, self.caller))
        return decl

    def _fallback_memory(self, params: dict[str, Any], mark: Mark) -> None:
        """A Fallback without `memory`: from version 2 it remembers (BT.CPP's Fallback); in version 1 it
        re-checks, as it always did, with a warning (a BT.CPP 4 XML file says which it is by its tag)."""
        if self.versions.get(mark.file, 1) >= FALLBACK_MEMORY_VERSION:
            params["memory"] = True
        elif Path(mark.file).suffix.lower() != ".xml":
            self.warnings.append(
                f"{mark}: warning: in a version 1 file a Fallback without 'memory' re-checks its earlier "
                "children on every tick (BT.CPP's Fallback resumes at the running child): write "
                "ReactiveFallback to keep that, or 'memory: true' to resume (the default from version 2)")

    def _unknown_type(self, name: str) -> str:
        message = f"unknown node type '{name}'{self.registry.suggest(name)}"
        if self.plugin_warnings:
            message += "; note: " + "; ".join(self.plugin_warnings)
        return message

    # -- the start and success sections -------------------------------------------------------------
    def _setup(self, data: dict[Any, Any], marks: Marks) -> dict[str, list[str]]:
        """`setup:` is a mapping state -> [object names] (states: SETUP_STATES); which objects can be in
        a state is the backend's to say when it arranges the cell."""
        raw = data["setup"]
        if not isinstance(raw, dict) or not raw:
            self._err(marks.value(data, "setup"), "'setup' must be a mapping of state: [objects], like "
                      "{open: [bottle_a, glass]}")
            return {}
        out: dict[str, list[str]] = {}
        for state, names in raw.items():
            if state not in SETUP_STATES:
                self._err(marks.key(raw, state), f"setup: unknown state '{state}'"
                          f"{did_you_mean(str(state), SETUP_STATES)} (states: {', '.join(SETUP_STATES)})")
            elif not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
                self._err(marks.value(raw, state), f"setup.{state} must be a non-empty list of object names")
            else:
                out[state] = list(names)
        both = set(out.get("open", [])) & set(out.get("closed", []))
        if both:
            self._err(marks.value(data, "setup"), f"setup: {', '.join(sorted(both))} both open and closed")
        return out

    def _expect(self, raw: Any, data: dict[Any, Any], marks: Marks) -> list[Expectation]:
        """`expect:` is a mapping subtask -> list of predicates, each `{name: {args}}` or
        `{each: {items, as, expect: {name: {args}}}}`; only the structure is checked here (the predicates
        are the evaluator's)."""
        out: list[Expectation] = []
        if not isinstance(raw, dict) or not raw:
            self._err(marks.value(data, "expect"), "'expect' must be a mapping of subtask: [predicates]")
            return out
        for subtask, entries in raw.items():
            if not isinstance(entries, list) or not entries:
                self._err(marks.value(raw, subtask), f"expect.{subtask} must be a non-empty list of predicates "
                          "like {held: {object: red_cube}}")
                continue
            for i, entry in enumerate(entries):
                where = f"expect.{subtask}[{i}]"
                found = self._predicate(entry, entries, i, marks, where)
                if found is None:
                    continue
                name, args, mark = found
                if name != "each":
                    out.append(Expectation(str(subtask), name, args, mark))
                    continue
                for key in args:
                    if key not in EACH_KEYS:
                        self._err(marks.key(args, key), f"{where}: unknown key '{key}' of each"
                                  f"{did_you_mean(str(key), EACH_KEYS)} (each takes items, as, expect)")
                missing = [k for k in EACH_KEYS if k not in args]
                if missing:
                    self._err(mark, f"{where}: each needs {', '.join(missing)}")
                    continue
                if not isinstance(args["as"], str) or not args["as"].isidentifier():
                    self._err(marks.value(args, "as"), f"{where}: each's 'as' must be a name")
                    continue
                if not isinstance(args["items"], (list, str)):
                    self._err(marks.value(args, "items"), f"{where}: each's 'items' must be a list or \"{{key}}\"")
                    continue
                inner = self._predicate(args["expect"], args, "expect", marks, f"{where}.each")
                if inner is not None and inner[0] == "each":
                    self._err(inner[2], f"{where}: each cannot hold another each")
                elif inner is not None:
                    out.append(Expectation(str(subtask), inner[0], inner[1], inner[2], (args["items"], args["as"])))
        return out

    def _predicate(self, entry: Any, container: Any, key: Any, marks: Marks,
                   where: str) -> tuple[str, dict[Any, Any], Mark] | None:
        """(name, args, mark) of `{name: {args}}` (or a bare name), else None with the problem reported."""
        if isinstance(entry, str):
            return entry, {}, marks.value(container, key)
        if isinstance(entry, dict) and len(entry) == 1:
            name, args = next(iter(entry.items()))
            args = {} if args is None else args
            if not isinstance(name, str):
                self._err(marks.key(entry, name), f"{where}: a predicate's name must be a string, got {name!r} "
                          "(YAML reads on, off, yes, no as booleans: quote them)")
            elif isinstance(args, dict):
                return name, args, marks.key(entry, name)
            else:
                self._err(marks.value(entry, name), f"{where}: the arguments of '{name}' must be a mapping")
            return None
        self._err(marks.value(container, key), f"{where}: a predicate is a mapping with one key, its name "
                  "(like {placed: {object: red_cube, target: tray}})")
        return None

    # -- whole-document checks -----------------------------------------------------------------------
    def _check_subtree_refs(self) -> None:
        names: dict[str | None, set[str]] = {}
        for decl, body, marks, caller in self.pending_refs:
            ref = decl.params["ref"]
            definition = self.subtrees.get(ref)
            if definition is None:
                self._err(marks.value(body, "ref"), f"unknown subtree '{ref}'{did_you_mean(ref, self.subtrees)}")
                continue
            for arg in decl.args:
                if arg not in definition.ports:
                    self._err(marks.key(body, arg), f"unknown port '{arg}' of subtree '{ref}'"
                              f"{did_you_mean(str(arg), definition.ports)}")
            autoremap = body.get(AUTOREMAP) is True
            if autoremap:
                if caller not in names:
                    names[caller] = self._caller_names(caller)
                decl.args.update({port: "{" + port + "}" for port in definition.ports
                                  if port not in decl.args and port in names[caller]})
            for port in definition.ports.values():
                if port.required and port.name not in decl.args:
                    why = f" ({AUTOREMAP}: the caller has no entry '{port.name}')" if autoremap else ""
                    self._err(decl.mark, f"SubTree '{ref}': missing required port '{port.name}'{why}")
                value = decl.args.get(port.name)
                if port.choices and port.name in decl.args and _literal(value):
                    problem = choice_problem(port.name, value, port.choices)
                    if problem:
                        self._err(marks.value(body, port.name), f"SubTree '{ref}': port {problem}")

    def _caller_names(self, caller: str | None) -> set[str]:
        """The entries a caller has, for `_autoremap`: the ports of the subtree `caller` (None: the main
        file's blackboard entries, its own and its includes', and what its `expect:` reads), and every
        entry its own nodes name (by `{key}` or as a plain name like SetBlackboard's `key`), the arguments
        of its SubTree calls included, not what the subtrees it calls name inside."""
        if caller is None:
            found = set(self.included_blackboard) | set(self.main_blackboard)
            for e in self.expect:
                read = compile_value([e.args, *([e.each[0]] if e.each else [])]).refs()
                found |= {ref.name for ref in read if not (e.each and ref.name == e.each[1])}
            root = self.main_root
        else:
            found = set(self.subtrees[caller].ports)
            root = self.subtrees[caller].root
        stack = [root] if root is not None else []
        while stack:
            decl = stack.pop()
            values = decl.args.values() if decl.type == SUBTREE_TYPE else decl.params.values()
            found |= {ref.name for ref in compile_value(list(values)).refs()}
            found |= {value for name, value in decl.params.items() if isinstance(value, str)
                      and name in decl.spec.params and decl.spec.params[name].names_entry}
            stack += [] if decl.type == SUBTREE_TYPE else decl.children
        return {name for name in found if not name.startswith("/")}

    def _check_pose_refs(self) -> None:
        for name, mark, type_name in self.pending_poses:
            if name not in self.poses:
                self._err(mark, f"{type_name}: unknown pose '{name}'{did_you_mean(name, self.poses)}"
                          + ("" if self.poses else " (no file defines 'poses:')"))

    def _check_recursion(self) -> None:
        def refs(decl: NodeDecl | None) -> Iterator[NodeDecl]:
            if decl is None:
                return
            if decl.spec.type == SUBTREE_TYPE:
                yield decl
            for child in decl.children:
                yield from refs(child)

        done: set[str] = set()

        def visit(name: str, stack: list[str]) -> None:
            if name in done or name not in self.subtrees:
                return
            for decl in refs(self.subtrees[name].root):
                ref = decl.params["ref"]
                if ref in stack:
                    cycle = " -> ".join([*stack[stack.index(ref):], ref])
                    self._err(decl.mark, f"recursive subtree: {cycle}")
                else:
                    visit(ref, [*stack, ref])
            done.add(name)

        for name in self.subtrees:
            visit(name, [name])

    def _err(self, mark: Mark, message: str) -> None:
        self.problems.append(f"{mark}: {message}")


def _literal(value: Any) -> bool:
    """Whether a value is known when the file is read (not a string naming blackboard entries)."""
    return not (isinstance(value, str) and has_refs(value))


def _flatten(branches: dict[str, Any]) -> list[NodeDecl]:
    children: list[NodeDecl] = []
    for value in branches.values():
        children += list(value.values()) if isinstance(value, dict) else value if isinstance(value, list) else [value]
    return children
