"""YAML reading that keeps line and column of every mapping key and item, and finds duplicate keys.

pyyaml's `safe_load` silently keeps the last of two equal keys and forgets positions; this composes the
node graph instead and builds plain Python values beside a `Marks` table of positions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..util.fileio import read_bytes

# libyaml's parser when pyyaml was built with it (about 10x faster), with the same marks and errors
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

# Values that aliases (`*name`) may expand to in one file. Every alias is built as a fresh copy (the
# checks and marks need distinct containers), so nested aliases grow exponentially: ten levels of ten
# aliases in 545 bytes ask for 10^10 values (a "billion laughs"). Real files reuse a pose or a list.
ALIAS_BUDGET = 10_000
# A tree file, with its blackboard. Reading one costs about 180 times its size in memory (a 3.7 MB file of
# 120 000 Log nodes took 680 MB and 30 s to validate); the largest tree shipped is 11 KB.
MAX_FILE_BYTES = 2 * 2**20


class _AliasBudgetExceeded(Exception):
    pass


@dataclass(frozen=True)
class Mark:
    file: str
    line: int  # 1-based
    column: int  # 1-based

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass
class Marks:
    """Positions in one file: of containers, of their keys and of their values/items (by container id)."""

    file: str
    containers: dict[int, Mark] = field(default_factory=dict)
    keys: dict[tuple[int, Any], Mark] = field(default_factory=dict)
    values: dict[tuple[int, Any], Mark] = field(default_factory=dict)
    keep: list[Any] = field(default_factory=list)  # holds the containers so their ids stay unique

    def of(self, container: Any) -> Mark:
        return self.containers.get(id(container), Mark(self.file, 1, 1))

    def key(self, container: Any, key: Any) -> Mark:
        return self.keys.get((id(container), key)) or self.of(container)

    def value(self, container: Any, key: Any) -> Mark:
        return self.values.get((id(container), key)) or self.key(container, key)


def _mark(file: str, node: yaml.Node) -> Mark:
    return Mark(file, node.start_mark.line + 1, node.start_mark.column + 1)


def _read_text(path: Path) -> str:
    """A regular file's text, at most MAX_FILE_BYTES (fileio.read_bytes: a device or a FIFO is refused)."""
    return read_bytes(path, MAX_FILE_BYTES).decode("utf-8")


def load(path: str | Path, display: str | None = None) -> tuple[Any, Marks, list[str]]:
    """Parse a YAML file: (data, marks, problems). A syntax error is a problem, not an exception."""
    file = display or str(path)
    marks = Marks(file)
    try:
        text = _read_text(Path(path))
    except OSError as exc:
        return None, marks, [f"{file}:1:1: cannot read file: {exc.strerror or exc}"]
    except UnicodeDecodeError as exc:
        return None, marks, [f"{file}:1:1: cannot read file: {exc}"]
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
    except yaml.YAMLError as exc:
        m = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{file}:{m.line + 1}:{m.column + 1}" if m else f"{file}:1:1"
        problem = getattr(exc, "problem", None) or str(exc)
        return None, marks, [f"{where}: YAML syntax error: {problem}"]
    finally:
        loader.dispose()
    if node is None:
        return None, marks, []
    problems: list[str] = []
    try:
        data = _Builder(loader, marks, problems).build(node)
    except _AliasBudgetExceeded:
        return None, marks, [f"{file}:1:1: YAML aliases expand to more than {ALIAS_BUDGET} values; "
                             "refused (write the repeated parts out, or use a subtree)"]
    except RecursionError:
        return None, marks, [f"{file}:1:1: nesting too deep to read"]
    return data, marks, problems


class _Builder:
    """Plain values from a composed node graph, counting the values that aliases repeat."""

    def __init__(self, loader: yaml.SafeLoader, marks: Marks, problems: list[str]):
        self.loader, self.marks, self.problems = loader, marks, problems
        self.seen: set[int] = set()
        self.repeated = 0

    def build(self, node: yaml.Node, repeat: bool = False) -> Any:
        if isinstance(node, yaml.CollectionNode) and id(node) in self.seen:
            repeat = True  # an alias of a node already built: all it expands to counts against the budget
        self.seen.add(id(node))
        if repeat:
            self.repeated += 1
            if self.repeated > ALIAS_BUDGET:
                raise _AliasBudgetExceeded
        marks, problems = self.marks, self.problems
        if isinstance(node, yaml.MappingNode):
            out: dict[Any, Any] = {}
            marks.containers[id(out)] = _mark(marks.file, node)
            marks.keep.append(out)
            for key_node, value_node in node.value:
                key = self.build(key_node, repeat)
                if not isinstance(key, (str, int, float, bool)) and key is not None:
                    problems.append(f"{_mark(marks.file, key_node)}: mapping keys must be plain scalars")
                    continue
                if key in out:
                    first = marks.keys[(id(out), key)]
                    problems.append(f"{_mark(marks.file, key_node)}: duplicate key '{key}' "
                                    f"(first at line {first.line}); YAML would silently keep only the last")
                    continue
                marks.keys[(id(out), key)] = _mark(marks.file, key_node)
                marks.values[(id(out), key)] = _mark(marks.file, value_node)
                out[key] = self.build(value_node, repeat)
            return out
        if isinstance(node, yaml.SequenceNode):
            items: list[Any] = []
            marks.containers[id(items)] = _mark(marks.file, node)
            marks.keep.append(items)
            for i, item in enumerate(node.value):
                marks.values[(id(items), i)] = _mark(marks.file, item)
                items.append(self.build(item, repeat))
            return items
        try:
            return self.loader.construct_object(node, deep=True)
        except yaml.YAMLError as exc:
            problems.append(f"{_mark(marks.file, node)}: {getattr(exc, 'problem', exc)}")
            return None
        except ValueError:  # Python reads no integer of over 4300 digits
            problems.append(f"{_mark(marks.file, node)}: the number {node.value[:20]}... has {len(node.value)} "
                            "characters; refused")
            return None
