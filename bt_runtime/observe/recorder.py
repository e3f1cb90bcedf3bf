"""The flight recorder: every status transition, feedback message and blackboard change as JSON Lines.

One record a line, each with the tick number `tick` and clock time `t`:
`start` (tree name, the nodes with id, parent, path, type, name, location, the initial blackboard),
`status` (node, from, to), `feedback` (node, message), `bb` (key, value), `end` (status), and `nodes`
(the node table again, with each node's status and feedback, after a debugger swapped a reloaded subtree
in: the records after it number the nodes by the new table).
The file is flushed after every tick, so a crash loses at most the tick in progress. It is created new
(fileio.create_stream: a link, a device or a FIFO at the path is refused, not written through).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import py_trees
from py_trees.common import Status

from ..core.blackboard import Composite, Ref
from ..util.errors import UserError
from ..util.fileio import create_stream
from ..util.jsonsafe import to_jsonable

if TYPE_CHECKING:
    from ..core.blackboard import Blackboard
    from ..core.clock import Clock
    from ..core.context import Context
    from ..tree.loader import LoadedTree

FORMAT_VERSION = 2   # 2 adds `nodes` (a reload); version 1 logs read the same
READ_VERSIONS = (1, 2)


def preorder(root: py_trees.behaviour.Behaviour) -> list[tuple[py_trees.behaviour.Behaviour, int | None]]:
    """The nodes in pre-order with their parent's index; a node's index is its stable id."""
    out: list[tuple[py_trees.behaviour.Behaviour, int | None]] = []

    def walk(node: py_trees.behaviour.Behaviour, parent: int | None) -> None:
        index = len(out)
        out.append((node, parent))
        for child in node.children:
            walk(child, index)

    walk(root, None)
    return out


def describe(root: py_trees.behaviour.Behaviour, params: bool = False,
             ) -> tuple[list[py_trees.behaviour.Behaviour], list[dict[str, Any]]]:
    """The nodes in pre-order and their static descriptions: id, parent id, path ("a/b/c" by names), type
    (the YAML type when the loader recorded it, else the py_trees class name), name, location, `role`
    where the parent names its children's roles (a Switch's case label, a TryCatch's "try" or "catch"),
    and with `params` the node's YAML params and `ports` (`blackboard_ports`)."""
    nodes: list[py_trees.behaviour.Behaviour] = []
    table: list[dict[str, Any]] = []
    for node, parent in preorder(root):
        path = f"{table[parent]['path']}/{node.name}" if parent is not None else node.name
        row = {"id": len(table), "parent": parent, "path": path, "name": node.name,
               "type": getattr(node, "node_type", None) or type(node).__name__,
               "location": getattr(node, "location", "") or ""}
        role = getattr(nodes[parent], "child_role", None) if parent is not None else None
        if role is not None:
            row["role"] = role(node)
        if params:
            row["params"] = to_jsonable(getattr(node, "yaml_params", {}))
            row["ports"] = blackboard_ports(node)
        nodes.append(node)
        table.append(row)
    return nodes, table


def blackboard_ports(node: py_trees.behaviour.Behaviour) -> list[dict[str, str]]:
    """The blackboard entries a node's parameters name: `{param, key, dir}` with the absolute key (as
    resolved in the node's instance scope) and "in" or "out"; empty for nodes not built from parameters."""
    args = getattr(node, "args", None)
    if args is None or not hasattr(args, "params"):
        return []
    out: list[dict[str, str]] = []
    for name, value in args.params.items():
        direction = args.spec.params[name].direction if name in args.spec.params else "in"
        out.extend({"param": name, "key": args.scope.key(ref.name), "dir": direction} for ref in _refs(value))
    return out


def _refs(value: Any) -> list[Ref]:
    if isinstance(value, Ref):
        return [value]
    if isinstance(value, Composite):
        items = value.items.values() if value.is_dict else value.items
        return [ref for item in items for ref in _refs(item)]
    return []


def node_table(root: py_trees.behaviour.Behaviour) -> list[dict[str, Any]]:
    """`describe`'s table with the params (the flight recorder's `start` record, `show`)."""
    return describe(root, params=True)[1]


class TextSink(Protocol):
    """What FlightRecorder writes its lines to: an open text stream, or anything with these two."""

    def write(self, text: str, /) -> object: ...
    def flush(self) -> None: ...


class FlightRecorder:
    """A runner observer writing the run to `path` (or an open text stream)."""

    def __init__(self, path: str | Path | TextSink):
        self._name = str(path) if isinstance(path, (str, Path)) else getattr(path, "name", "the flight log")
        self._broken = False  # a write failed (a full disk): nothing more is written
        self._file: IO[str] | None = None  # the file it opened (and closes), if given a path
        self._out: TextSink
        try:
            if isinstance(path, (str, Path)):
                self._file = self._out = create_stream(path, "w", encoding="utf-8")
            else:
                self._out = path
        except OSError as exc:
            raise UserError(f"cannot write the flight log {self._name}: {exc.strerror or exc}") from None
        self._nodes: list[py_trees.behaviour.Behaviour] = []
        self._status: list[Status] = []
        self._feedback: list[str] = []
        self._pending: list[str] = []
        self._tick = 0
        self._now = 0.0
        self._board: Blackboard | None = None
        self._clock: Clock | None = None

    def _emit(self, record: dict[str, Any]) -> None:
        self._pending.append(json.dumps(record, separators=(",", ":")))

    def _flush(self) -> None:
        if self._broken:
            self._pending.clear()
            return
        try:
            if self._pending:
                self._out.write("\n".join(self._pending) + "\n")
                self._pending.clear()
            self._out.flush()
        except OSError as exc:  # the run stops: a run without its log is not what was asked for
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """The UserError for a write that failed, the first time one does (later ones write nothing)."""
        if not self._broken:
            self._broken = True
            raise UserError(f"cannot write the flight log {self._name}: {exc.strerror or exc}; the tree was "
                            "halted (the log ends at the last tick written)") from None

    def _on_write(self, key: str, value: Any) -> None:
        # written during the tick in progress (or between ticks, by a service): stamped with the next tick
        if self._clock is None:
            raise RuntimeError("the flight recorder heard a blackboard write before its run started")
        self._emit({"ev": "bb", "tick": self._tick + 1, "t": self._clock.now(), "key": key,
                    "value": to_jsonable(value)})

    def start(self, tree: LoadedTree, context: Context) -> None:
        self._nodes, nodes = describe(tree.root, params=True)
        self._status = [n.status for n in self._nodes]
        self._feedback = [n.feedback_message for n in self._nodes]
        self._board = board = tree.blackboard
        self._clock = context.clock
        self._now = context.clock.now()
        self._emit({"ev": "start", "version": FORMAT_VERSION, "tick": 0, "t": self._now,
                    "tree": getattr(tree, "name", ""), "nodes": nodes,
                    "blackboard": {k: to_jsonable(v) for k, v in board.items()}})
        board.subscribe(self._on_write)   # before a write that may fail: stop() unsubscribes it
        self._flush()

    def tick(self, tree: LoadedTree, tick_count: int, now: float) -> None:
        self._tick, self._now = tick_count, now
        self._diff()
        self._flush()

    def tree_changed(self, tree: LoadedTree) -> None:
        """A subtree was swapped in (bt_runtime.run.debugger): what changed before the swap, then the new node
        table with every node's status and feedback; later records number the nodes by it."""
        self._diff()
        self._nodes, nodes = describe(tree.root, params=True)
        self._status = [n.status for n in self._nodes]
        self._feedback = [n.feedback_message for n in self._nodes]
        self._emit({"ev": "nodes", "tick": self._tick, "t": self._now, "nodes": nodes,
                    "status": [s.name for s in self._status], "feedback": self._feedback})
        self._flush()

    def _diff(self) -> None:
        status, feedback, emit = self._status, self._feedback, self._emit
        for i, node in enumerate(self._nodes):
            if node.status is not status[i]:
                emit({"ev": "status", "tick": self._tick, "t": self._now, "node": i,
                      "from": status[i].name, "to": node.status.name})
                status[i] = node.status
            if node.feedback_message != feedback[i]:
                feedback[i] = node.feedback_message
                emit({"ev": "feedback", "tick": self._tick, "t": self._now, "node": i, "message": feedback[i]})

    def stop(self, tree: LoadedTree, status: Status) -> None:
        self._diff()  # the halt after the last tick
        self._emit({"ev": "end", "tick": self._tick, "t": self._now, "status": status.name})
        try:
            self._flush()
        finally:   # released also when the last write failed
            if self._board is not None:
                self._board.unsubscribe(self._on_write)
                self._board = None
            if self._file is not None:
                try:
                    self._file.close()
                except OSError as exc:
                    self._fail(exc)

