"""Reading BehaviorTree.CPP 4 XML: `load` reads a `.xml` tree into the data a YAML tree file holds (then
checked like one). Writing (`write_xml`, the `<TreeNodesModel>` that lets Groot2 open, edit and save a
tree with our node types and their ports) is `bt_runtime.interop.btcpp_write`.

The mapping (docs/interop.md): built-in node types become BT.CPP's built-ins (btcpp_map), the others
custom nodes of the same name; every subtree a `<BehaviorTree>`, its ports the `<SubTree>` model's ports
(no default: required); a `<SubTree>` element's attributes are its port arguments (`{key}` remaps,
other text sets the value, `{=}` and `_autoremap="true"` remap to the same name); the tree's initial
blackboard is the main tree's model ports with their defaults, its poses, `setup` and `expect` that model's
metadata. `Delay`, the `Loop*` decorators and scripts of literals become compositions of our nodes.
What cannot be expressed (other scripts, pre- and post-conditions, built-ins without an equivalent) is
refused naming the element and the nearest equivalent.

py_trees 2.6 ships an experimental BT.CPP XML parser (py_trees.parsers.behaviour_tree_xml); it is not
used: it builds py_trees behaviours from `PortsMixin` classes directly (our node types are registry
factories checked before anything is built), inlines every subtree (ours keep their instance scopes),
keeps no line numbers for messages, and does not write XML.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.parsers import expat

from ..core.blackboard import parse_ref
from ..core.poses import is_number
from ..core.registry import REGISTRY, Registry
from ..util.fileio import read_bytes
from . import btcpp_map as bmap
from . import btcpp_script, btcpp_values
from .yamlsource import MAX_FILE_BYTES, Mark, Marks

FORMAT = "4"
# Elements nested in one file, <root> and <BehaviorTree> included. The reader, the checks and the tree
# recurse several frames per level (writing YAML the most); a real tree nests a dozen levels.
MAX_DEPTH = 100
SUBTREE = "SubTree"
# stands in for a refused node (already reported) so that the checks do not report its absence again
_STAND_IN = "Success"


# -- reading --------------------------------------------------------------------------------------------
@dataclass
class Element:
    """One XML element with the position of its start tag."""

    tag: str
    attrs: dict[str, str]
    mark: Mark
    children: list[Element] = field(default_factory=list)


class _TooDeep(Exception):
    pass


def parse(path: str | Path, display: str) -> tuple[Element | None, list[str]]:
    """The document's root element, or None and the problem (unreadable file, XML syntax, nesting)."""
    try:
        data = read_bytes(path, MAX_FILE_BYTES)   # a tree file's bound, as for YAML
    except OSError as exc:
        return None, [f"{display}:1:1: cannot read file: {exc.strerror or exc}"]
    parser = expat.ParserCreate()
    stack: list[Element] = []
    top: list[Element] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        mark = Mark(display, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        if len(stack) == MAX_DEPTH:
            raise _TooDeep(mark)
        element = Element(tag, attrs, mark)
        (stack[-1].children if stack else top).append(element)
        stack.append(element)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        lines = data.splitlines()
        line = lines[exc.lineno - 1] if exc.lineno <= len(lines) else b""
        # BT.CPP's parser (tinyxml2) takes a bare & or < in an attribute (a script's `&&`): XML does not
        hint = (" (in XML an & is written &amp; and a < &lt;, a script's && as &amp;&amp;)"
                if line[exc.offset:exc.offset + 1] in (b"&", b"<") else "")
        return None, [f"{display}:{exc.lineno}:{exc.offset + 1}: XML syntax error: "
                      f"{expat.errors.messages[exc.code]}{hint}"]
    except _TooDeep as exc:
        return None, [f"{exc.args[0]}: nesting too deep (more than {MAX_DEPTH} levels of elements)"]
    return top[0], []


def load(path: str | Path, display: str | None = None, registry: Registry = REGISTRY, main: bool = True
         ) -> tuple[Any, Marks, list[str]]:
    """Read a BT.CPP 4 XML tree as tree-file data: (data, marks, problems), like `yamlsource.load`. An
    included file (`main` false) contributes every `<BehaviorTree>` as a subtree."""
    display = display or str(path)
    root, problems = parse(path, display)
    marks = Marks(display)
    if root is None:
        return None, marks, problems
    reader = _XmlReader(registry, marks)
    data = reader.document(root, main)
    return data, marks, problems + reader.problems


@dataclass
class _SubtreeModel:
    ports: dict[str, str | None]  # name -> default text (None: no default, so required)
    metadata: dict[str, str]
    mark: Mark
    choices: dict[str, str] = field(default_factory=dict)  # name -> `a;b;c` (our `choices` attribute)


class _XmlReader:
    def __init__(self, registry: Registry, marks: Marks):
        self.registry = registry
        self.marks = marks
        self.problems: list[str] = []
        self.models: dict[str, _SubtreeModel] = {}
        self.trees: dict[str, Element] = {}
        self.extra_ports: dict[str, dict[str, Mark]] = {}  # subtree -> ports used by instances, not modelled
        self.unnamed = 0  # <BehaviorTree> elements without an ID so far

    def document(self, root: Element, is_main: bool) -> dict[str, Any] | None:
        if root.tag != "root":
            self._err(root.mark, f"<{root.tag}>: a BT.CPP tree file's top element is <root BTCPP_format=\"4\">")
            return None
        if root.attrs.get("BTCPP_format", FORMAT) != FORMAT:  # none: read as 4, as BT.CPP 4 does (with a warning)
            self._err(root.mark, f"<root>: BTCPP_format=\"{root.attrs['BTCPP_format']}\": only BT.CPP 4 files "
                      f"(BTCPP_format=\"{FORMAT}\") are read")
            return None
        includes: list[str] = []
        for child in root.children:
            if child.tag == "BehaviorTree":
                self._tree_element(child)
            elif child.tag == "TreeNodesModel":
                self._models(child)
            elif child.tag == "include" and "path" in child.attrs:
                includes.append(child.attrs["path"])
            else:
                self._err(child.mark, f"<{child.tag}>: expected <BehaviorTree>, <TreeNodesModel> or <include path=...>")
        main = self._main_id(root) if is_main else None
        if main is None and is_main:
            return None
        for element in self.trees.values():
            self._scan_instances(element)
        data = self._mapping(root.mark, {"version": 1})
        if main is not None:
            data["name"] = main
            if main in self.models:
                self._main_model(data, main, self.models[main])
            data["root"] = self._tree_root(self.trees[main])
        elif (own := root.attrs.get("main_tree_to_execute")) in self.models:
            self._main_model(data, own, self.models[own], included=True)  # its tree stays a subtree, as in BT.CPP
        if includes:
            data["include"] = self._list(root.mark, includes)
        subtrees = {tid: self._subtree(tid, el) for tid, el in self.trees.items() if tid != main}
        if subtrees:
            data["subtrees"] = self._mapping(root.mark, subtrees)
        return data

    def _tree_element(self, element: Element) -> None:
        tree_id = element.attrs.get("ID")
        if tree_id is None:  # BT.CPP names it so
            tree_id = f"BehaviorTree_{self.unnamed}"
            self.unnamed += 1
        if not tree_id:
            self._err(element.mark, "<BehaviorTree>: empty attribute ID")
        elif tree_id in self.trees:
            self._err(element.mark, f"<BehaviorTree ID=\"{tree_id}\">: defined twice (first at line "
                      f"{self.trees[tree_id].mark.line})")
        else:
            self.trees[tree_id] = element

    def _main_id(self, root: Element) -> str | None:
        main = root.attrs.get("main_tree_to_execute")
        if main is None and len(self.trees) == 1:
            return next(iter(self.trees))
        if main is None:
            self._err(root.mark, "<root>: several <BehaviorTree> and no main_tree_to_execute attribute to say "
                      f"which to run (one of {', '.join(self.trees)})" if self.trees else "<root>: no <BehaviorTree>")
            return None
        if main not in self.trees:
            self._err(root.mark, f"<root>: main_tree_to_execute=\"{main}\" names no <BehaviorTree>")
            return None
        return main

    def _models(self, element: Element) -> None:
        for model in element.children:
            if model.tag != SUBTREE:
                continue  # node models: ours come from the registry
            ports: dict[str, str | None] = {}
            choices: dict[str, str] = {}
            metadata: dict[str, str] = {}
            for item in model.children:
                if item.tag in ("input_port", "output_port", "inout_port") and "name" in item.attrs:
                    ports[item.attrs["name"]] = item.attrs.get("default")
                    if "choices" in item.attrs:
                        choices[item.attrs["name"]] = item.attrs["choices"]
                elif item.tag == "MetadataFields":
                    for meta in item.children:
                        metadata.update(meta.attrs)
            if "ID" not in model.attrs:
                self._err(model.mark, "<SubTree> model: missing attribute ID (the subtree it describes)")
            self.models[model.attrs.get("ID", "")] = _SubtreeModel(ports, metadata, model.mark, choices)

    def _main_model(self, data: dict[str, Any], tree_id: str, model: _SubtreeModel, included: bool = False) -> None:
        """The main tree's model: the file's description, plugins, poses, `setup` and `expect` (not of an included file)
        and initial blackboard (its ports' defaults; an included file's ports without one are ports only)."""
        if "description" in model.metadata and not included:
            data["description"] = model.metadata["description"]
        if model.metadata.get("plugins"):
            data["plugins"] = self._list(model.mark, model.metadata["plugins"].split(";"))
        for key in ("poses",) if included else ("poses", "setup", "expect"):
            if key in model.metadata:
                value = self._value(model.metadata[key], "object", model.mark)
                data[key] = self._mapping(model.mark, value) if isinstance(value, dict) else value
        entries = {}
        for name, default in model.ports.items():
            if default is None and not included:
                self._err(model.mark, f"<SubTree ID=\"{tree_id}\"> model: port '{name}' of the main tree "
                          "has no default (its defaults are the initial blackboard)")
            elif default is not None:
                entries[name] = self._value(default, "any", model.mark)
        if entries:
            data["blackboard"] = self._mapping(model.mark, entries)

    def _scan_instances(self, element: Element) -> None:
        """Note the ports each subtree's instances pass that its model does not declare."""
        for child in element.children:
            if child.tag == SUBTREE and "ID" in child.attrs:
                declared = self.models.get(child.attrs["ID"])
                for attr in child.attrs:
                    if not attr.startswith("_") and attr not in ("ID", "name") and (
                            declared is None or attr not in declared.ports):
                        self.extra_ports.setdefault(child.attrs["ID"], {})[attr] = child.mark
            self._scan_instances(child)

    def _subtree(self, tree_id: str, element: Element) -> dict[str, Any]:
        model = self.models.get(tree_id)
        body: dict[str, Any] = {}
        if model and "description" in model.metadata:
            body["description"] = model.metadata["description"]
        ports: dict[str, Any] = {}
        if model is not None:
            for name, default in model.ports.items():
                spec: dict[str, Any] = {"required": True} if default is None else {
                    "default": self._value(default, "any", model.mark)}
                if name in model.choices:
                    spec["choices"] = self._list(model.mark, self._value(model.choices[name], "array", model.mark))
                ports[name] = self._mapping(model.mark, spec)
        for name in self.extra_ports.get(tree_id, {}):
            ports[name] = self._mapping(element.mark, {})
        if ports:
            body["ports"] = self._mapping(element.mark, ports)
        body["root"] = self._tree_root(element)
        return self._mapping(element.mark, body)

    def _tree_root(self, element: Element) -> Any:
        if len(element.children) != 1:
            self._err(element.mark, f"<BehaviorTree ID=\"{element.attrs.get('ID', '')}\">: must hold exactly "
                      f"one root node (found {len(element.children)})")
            return _STAND_IN
        return self._node(element.children[0])

    # -- nodes ---------------------------------------------------------------------------------------
    def _node(self, el: Element) -> Any:
        tag = el.attrs.get("ID", el.tag) if el.tag in ("Action", "Condition", "Control", "Decorator") else el.tag
        where = f'<{el.tag} ID="{el.attrs["ID"]}">' if "ID" in el.attrs else f"<{el.tag}>"
        refused = [a for a in el.attrs if a in bmap.CONDITION_ATTRIBUTES]
        if refused:
            self._err(el.mark, f"{where}: pre- and post-conditions ({', '.join(refused)}) are scripts, which "
                      f"bt-runtime does not run; nearest: a Sequence of {bmap.CHECK_NODE} "
                      "and the node")
        if tag in bmap.UNSUPPORTED:
            self._err(el.mark, f"{where}: {tag} has no bt-runtime equivalent: {bmap.UNSUPPORTED[tag]}")
            return _STAND_IN
        if tag == SUBTREE:
            return self._subtree_node(el, where)
        attrs = {k: v for k, v in el.attrs.items()
                 if k not in bmap.METADATA_ATTRIBUTES and k not in bmap.CONDITION_ATTRIBUTES
                 and not (k == "ID" and tag != el.tag)}
        if tag in bmap.SWITCH_TAGS:
            return self._switch(el, where, bmap.SWITCH_TAGS[tag], attrs)
        if tag == bmap.TRY_CATCH:
            return self._try_catch(el, where, attrs)
        if tag == bmap.DELAY:
            return self._delay(el, where, attrs)
        if tag in bmap.SCRIPT_TAGS:
            return self._script(el, where, tag, attrs)
        if tag in bmap.LOOP_TYPES:
            return self._loop(el, where, tag, attrs)
        candidates = bmap.builtins_of_tag(tag)
        builtin = next((b for b in candidates if b.accepts(attrs)), None)
        if candidates and builtin is None:
            form = " ".join(f'{k}="{attrs.get(k, bmap.BTCPP_DEFAULTS.get((tag, k)))}"'
                            for k in candidates[0].constants)
            self._err(el.mark, f"{where}: {form} has no bt-runtime equivalent; {bmap.FORMS[tag]}")
            return _STAND_IN
        type_name = builtin.ours if builtin else tag
        spec = self.registry.get(type_name)
        params: dict[str, Any] = {}
        if builtin:
            ours_spec = self.registry.spec(builtin.ours)
            params.update({k: v for k, v in builtin.fixed.items() if ours_spec.params[k].default != v})
            ours = {port: name for name, port in builtin.ports.items()}
            for attr, text in attrs.items():
                if attr in builtin.constants:
                    continue
                name = ours.get(attr, "name" if attr == "name" else None)
                if name is None:
                    self._err(el.mark, f"{where}: port '{attr}' of BT.CPP's {tag} has no bt-runtime equivalent")
                    continue
                value = self._value(text, ours_spec.params[name].type, el.mark)
                if value == -1 and (tag, attr) in bmap.FOREVER:
                    self._err(el.mark, f"{where}: {attr}=\"-1\" (forever) has no bt-runtime equivalent; nearest: "
                              f"{bmap.FOREVER[tag, attr]} with a number of times")
                    return _STAND_IN
                scale = builtin.scale.get(name)
                if scale and not isinstance(value, (int, float)):
                    self._err(el.mark, f"{where}: '{attr}' must be a number of milliseconds to be read as "
                              f"{type_name} '{name}' (found {text!r})")
                params[name] = value / scale if scale and isinstance(value, (int, float)) else value
        else:
            for attr, text in attrs.items():
                param = spec.params.get(attr) if spec else None
                params[attr] = self._value(text, param.type if param else "any", el.mark)
        if spec is not None and spec.child_params:
            key = spec.child_params[0].name
            many = spec.params[key].type == "nodes"
            children = [self._node(child) for child in el.children]
            if many:
                params[key] = self._list(el.mark, children)
            elif len(children) == 1:
                params[key] = children[0]
            elif children:
                self._err(el.mark, f"{where}: a decorator has exactly one child (found {len(children)})")
        elif el.children:
            self._err(el.children[0].mark, f"{where}: {type_name} takes no child nodes")
        return self._mapping(el.mark, {type_name: self._mapping(el.mark, params)})

    def _switch(self, el: Element, where: str, n: int, attrs: dict[str, str]) -> Any:
        """`<SwitchN>` as our Switch; a default that is a bare `<AlwaysFailure/>` is no default (the same)."""
        labels = [attrs.get(f"case_{i}", "") for i in range(1, n + 1)]  # a missing one is a problem
        allowed = {"name", "variable", *(f"case_{i}" for i in range(1, n + 1))}
        problems = [f"missing attribute {a}" for a in ("variable", *(f"case_{i}" for i in range(1, n + 1)))
                    if a not in attrs] + [f"unknown attribute {a}" for a in attrs if a not in allowed]
        if len(el.children) != n + 1:
            problems.append(f"needs {n + 1} children, the {n} cases and the default (found {len(el.children)})")
        if problems:
            self._err(el.mark, f"{where}: " + "; ".join(problems))
            return _STAND_IN
        children = [self._node(child) for child in el.children]
        params: dict[str, Any] = {"variable": self._value(attrs["variable"], "any", el.mark),
                                  "cases": self._mapping(el.mark, dict(zip(labels, children[:n], strict=True)))}
        last = el.children[-1]
        if not (last.tag == "AlwaysFailure" and not last.children and set(last.attrs) <= set(bmap.METADATA_ATTRIBUTES)):
            params["default"] = children[-1]
        if "name" in attrs:
            params["name"] = attrs["name"]
        return self._mapping(el.mark, {"Switch": self._mapping(el.mark, params)})

    def _try_catch(self, el: Element, where: str, attrs: dict[str, str]) -> Any:
        extra = [a for a in attrs if a not in ("name", "catch_on_halt")]
        if extra or attrs.get("catch_on_halt", "false") != "false" or len(el.children) < 2:
            self._err(el.mark, f"{where}: only the form with at least 2 children (the try children, then the catch) "
                      "and catch_on_halt=\"false\" has a bt-runtime equivalent")
            return _STAND_IN
        children = [self._node(child) for child in el.children]
        params = {"try": self._list(el.mark, children[:-1]), "catch": children[-1],
                  **({"name": attrs["name"]} if "name" in attrs else {})}
        return self._mapping(el.mark, {bmap.TRY_CATCH: self._mapping(el.mark, params)})

    def _composed_problems(self, el: Element, tag: str, attrs: dict[str, str], required: str) -> list[str]:
        """What keeps a Delay or Loop element from being read: ports not BT.CPP's, a missing one, children."""
        problems = [f"port '{a}' of BT.CPP's {tag} has no bt-runtime equivalent"
                    for a in attrs if a != "name" and a not in bmap.LIBRARY[tag]]
        if required not in attrs:
            problems.append(f"missing attribute {required}")
        if len(el.children) != 1:
            problems.append(f"a decorator has exactly one child (found {len(el.children)})")
        return problems

    def _delay(self, el: Element, where: str, attrs: dict[str, str]) -> Any:
        """`<Delay delay_msec="N">child` as a Sequence (memory) of a Wait of N/1000 s and the child."""
        problems = self._composed_problems(el, bmap.DELAY, attrs, "delay_msec")
        msec = self._value(attrs["delay_msec"], "number", el.mark) if "delay_msec" in attrs else 0
        if not is_number(msec):
            problems.append(f"'delay_msec' must be a number of milliseconds (found {attrs['delay_msec']!r})")
        if problems:
            self._err(el.mark, f"{where}: " + "; ".join(problems))
            return _STAND_IN
        wait = self._one(el, "Wait", {"seconds": msec / 1000})
        return self._sequence(el, attrs, [wait, self._node(el.children[0])])

    def _one(self, el: Element, type_name: str, params: dict[str, Any]) -> dict[str, Any]:
        return self._mapping(el.mark, {type_name: self._mapping(el.mark, params)})

    def _sequence(self, el: Element, attrs: dict[str, str], children: list[Any]) -> dict[str, Any]:
        """A Sequence with memory (BT.CPP's) of these children, named as the element."""
        params: dict[str, Any] = {**({"name": attrs["name"]} if "name" in attrs else {}),
                                  "children": self._list(el.mark, children)}
        if self.registry.spec("Sequence").params["memory"].default is not True:
            params["memory"] = True
        return self._one(el, "Sequence", params)

    def _script(self, el: Element, where: str, tag: str, attrs: dict[str, str]) -> Any:
        """A Script of literal assignments as SetBlackboard nodes, a ScriptCondition or Precondition that
        tests one entry against a literal as a CheckBlackboard (btcpp_script)."""
        port = "if" if tag == "Precondition" else "code"
        code = attrs.get(port, "")
        allowed = {"name", port, *(("else",) if tag == "Precondition" else ())}
        pairs = btcpp_script.assignments(code) if tag == "Script" else None
        test = btcpp_script.test(code) if tag != "Script" else None
        children = 1 if tag == "Precondition" else 0
        shown = code if len(code) <= 60 else code[:60] + "..."
        wrong = (f"{port}=\"{shown}\"" if pairs is None and test is None
                 else f"port '{sorted(set(attrs) - allowed)[0]}'" if set(attrs) - allowed
                 else f"else=\"{attrs['else']}\"" if attrs.get("else", "FAILURE") != "FAILURE"
                 else f"{len(el.children)} children" if len(el.children) != children else None)
        if wrong:
            self._err(el.mark, f"{where}: {wrong} has no bt-runtime equivalent; {bmap.FORMS[tag]}")
            return _STAND_IN
        named = {"name": attrs["name"]} if "name" in attrs else {}
        if pairs is not None:
            if len(pairs) > 1:
                return self._sequence(el, attrs, [self._one(el, "SetBlackboard", {"key": k, "value": v})
                                                  for k, v in pairs])
            return self._one(el, "SetBlackboard", {**named, "key": pairs[0][0], "value": pairs[0][1]})
        if test is None:  # `wrong` above refuses a script that is neither assignments nor a test
            raise RuntimeError(f"{where}: {tag} code {code!r} read as neither assignments nor a test")
        key, equal, value = test
        if tag == "Precondition":
            named = {}  # the Sequence's
        check = self._one(el, "CheckBlackboard", {**(named if equal else {}), "key": key, "equals": value})
        if not equal:
            check = self._one(el, "Inverter", {**named, "child": check})
        return self._sequence(el, attrs, [check, self._node(el.children[0])]) if tag == "Precondition" else check

    def _loop(self, el: Element, where: str, tag: str, attrs: dict[str, str]) -> Any:
        """`<LoopInt queue="1;2;3" value="{x}">child` (or LoopDouble, LoopString, LoopBool; queue a `{key}`)
        as a ForEach of the items with `as` the key of `value`."""
        problems = self._composed_problems(el, tag, attrs, "queue")
        kind = bmap.LOOP_TYPES[tag]
        queue = attrs.get("queue", "")
        items: Any = queue
        if parse_ref(queue) is None:
            items = [btcpp_values.decode(text, kind) for text in queue.split(";")] if queue else []
            wrong = [text for text, item in zip(queue.split(";"), items, strict=False) if not _is_kind(item, kind)]
            if wrong:
                problems.append(f"queue item {wrong[0]!r} is not of type {kind}")
            items = [float(i) if kind == "number" else i for i in items]
        key = parse_ref(attrs.get("value", ""))
        if key is None or key.path:
            problems.append("value must name the entry each item is written to, as \"{key}\"")
        if attrs.get("if_empty", "SUCCESS") != "SUCCESS":
            problems.append(f"if_empty=\"{attrs['if_empty']}\" has no bt-runtime equivalent; nearest: ForEach, "
                            "which succeeds on an empty queue")
        if problems:
            self._err(el.mark, f"{where}: " + "; ".join(problems))
            return _STAND_IN
        if key is None:  # a problem above
            raise RuntimeError(f"{where}: {tag} without the entry its items are written to")
        params = {**({"name": attrs["name"]} if "name" in attrs else {}),
                  "items": items if isinstance(items, str) else self._list(el.mark, items),
                  "as": key.name, "child": self._node(el.children[0])}
        return self._one(el, "ForEach", params)

    def _subtree_node(self, el: Element, where: str) -> Any:
        ref = el.attrs.get("ID")
        if not ref:
            self._err(el.mark, f"{where}: missing attribute ID (the subtree's name)")
            return _STAND_IN
        params: dict[str, Any] = {"ref": ref}
        if "name" in el.attrs:
            params["name"] = el.attrs["name"]
        for attr, text in el.attrs.items():
            if attr in ("ID", "name", "_autoremap") or attr in bmap.METADATA_ATTRIBUTES:
                continue
            params[attr] = "{" + attr + "}" if text == "{=}" else self._value(text, "any", el.mark)
        autoremap = btcpp_values.decode(el.attrs.get("_autoremap", "false"), "boolean")
        if autoremap is True:
            model = self.models.get(ref)
            for port in [*(model.ports if model else ()), *self.extra_ports.get(ref, ())]:
                params.setdefault(port, "{" + port + "}")
            undeclared = sorted(self._keys_used(self.trees.get(ref)) - set(params))
            if undeclared:
                self._err(el.mark, f"{where}: _autoremap would share the entries {', '.join(undeclared)} that "
                          f"subtree '{ref}' does not declare as ports: declare them in its <TreeNodesModel> "
                          "<SubTree> model or remap them by name")
        elif autoremap is not False:
            self._err(el.mark, f"{where}: _autoremap must be true or false")
        return self._mapping(el.mark, {SUBTREE: self._mapping(el.mark, params)})

    def _keys_used(self, element: Element | None) -> set[str]:
        """The blackboard entries a subtree's own nodes name (not the root's `{/key}`)."""
        if element is None:
            return set()
        keys = set()
        for child in element.children:
            for attr, text in child.attrs.items():
                ref = parse_ref(text) if attr not in ("ID", "name") else None
                if ref is not None and not ref.name.startswith("/"):
                    keys.add(ref.name)
            keys |= self._keys_used(child) if child.tag != SUBTREE else set()
        return keys

    # -- values with marks ---------------------------------------------------------------------------
    def _value(self, text: str, type_name: str, mark: Mark) -> Any:
        try:
            return btcpp_values.decode(text, type_name)
        except ValueError as exc:
            shown = text if len(text) <= 60 else text[:60] + "..."
            self._err(mark, f"malformed {btcpp_values.JSON_PREFIX} value {shown!r}: {exc}")
            return text

    def _mapping(self, mark: Mark, items: dict[str, Any]) -> dict[str, Any]:
        out = dict(items)
        self.marks.containers[id(out)] = mark
        self.marks.keep.append(out)
        for key in out:
            self.marks.keys[(id(out), key)] = mark
            self.marks.values[(id(out), key)] = mark
        return out

    def _list(self, mark: Mark, items: list[Any]) -> list[Any]:
        out = list(items)
        self.marks.containers[id(out)] = mark
        self.marks.keep.append(out)
        for i in range(len(out)):
            self.marks.values[(id(out), i)] = mark
        return out

    def _err(self, mark: Mark, message: str) -> None:
        self.problems.append(f"{mark}: {message}")


def _is_kind(value: Any, kind: str) -> bool:
    """Whether a decoded queue item is of a Loop's item type (`string` takes any text)."""
    if kind in ("string", "boolean"):
        return kind == "string" or isinstance(value, bool)
    return not isinstance(value, bool) and (isinstance(value, int) or (kind == "number" and isinstance(value, float)))


# -- writing --------------------------------------------------------------------------------------------
