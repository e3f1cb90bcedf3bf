"""Breakpoints, stepping and subtree reloads in a running tree (`run --publish --debug`), commanded over the bus.

Commands are queries on `<prefix>/bt/<tree>/debug/command` whose payload is a `command` message (`client`,
`op`, `args`) and whose reply is a `reply` holding the debugger's state; every change of that state is
also published on `<prefix>/bt/<tree>/debug/state` (and a query there answers it). The ops:

- `break {node}`: pause before any node whose path (`job/approach/move`, as the view shows it) is NODE
  or ends with `/NODE` starts; `clear {node}`: that breakpoint, else every one that names the node at
  path NODE (every breakpoint without a node).
- `step`: go on until the next node starts, and pause before it (while not paused: pause at the next
  node that starts); `resume`: go on.
- `reload`: read the tree's files again (its subtrees, in its includes); if they are valid, every
  instance of a subtree whose definition changed is swapped for one built from the new definition at
  the next safe point; otherwise the errors (FILE:LINE:COLUMN: ...) are reported and the tree is kept.

A breakpoint takes effect only when its node would start (be initialised): a node already RUNNING is not
stopped (the motion it started goes on to its end). The runner is then held inside the tick, before that
node: nothing after it in the tick is ticked, so no node starts and no motion is commanded; the runner
meanwhile runs its services' hooks (the remote robot's lease), shows the tree to its observers and lets
the clock run (`Runner.idle`). Time passes while paused: a Timeout above the paused node, or the time
limit, that expires ends the pause as it ends a tick (the paused node is then not started).

A swap is safe when the old instance is not running and no running parent would skip it as done: it is
not ticked (INVALID), or its parent is not RUNNING. The swap happens between ticks or while paused; an
instance running when the reload comes keeps its old nodes until it ends (its next run has the new ones).
The main tree's own nodes are not reloaded (a change there is refused: restart the run).
"""

from __future__ import annotations

import logging
import threading
import uuid
import weakref
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import Status

from ..bus import messages
from ..bus.session import BusError
from ..core.blackboard import Overrides
from ..core.registry import did_you_mean
from ..nodes.base import NodeArgs
from ..nodes.core import SubTreeInstance
from ..observe.recorder import describe
from ..tree.loader import build_tree
from ..tree.treefile import SubtreeDef, TreeDoc
from ..util.errors import TreeError

if TYPE_CHECKING:
    from ..tree.loader import LoadedTree
    from .runner import Runner

log = logging.getLogger("bt_runtime.run.debugger")

OPS = ("break", "clear", "step", "resume", "reload", "state")


def debug_keys(keys: Any, tree: str) -> tuple[str, str]:
    """The command and state keys of tree `tree` (`*`: every tree) under the bus's `keys`."""
    base = keys.bt_status(tree).rsplit("/", 1)[0] + "/debug"
    return f"{base}/command", f"{base}/state"


def matches(path: str, pattern: str) -> bool:
    """Whether a breakpoint `pattern` names the node at `path`: the path itself, or its end after a `/`."""
    return path == pattern or path.endswith("/" + pattern)


class Debugger:
    """The debugger of one run: attached by the runner (`Runner(debugger=...)`), commanded over `bus`.
    `reread()` reads the tree's file again (a TreeDoc, or TreeError); `breakpoints` are set from the start
    (a ValueError names one that names no node)."""

    def __init__(self, tree: LoadedTree, bus: Any, reread: Callable[[], TreeDoc],
                 breakpoints: Sequence[str] = ()):
        self.tree = tree
        self.bus = bus
        self.reread = reread
        self.doc: TreeDoc = tree.doc
        self.command_key, self.state_key = debug_keys(bus.keys, tree.name)
        self.breakpoints: list[str] = []
        self._lock = threading.Lock()
        self._armed: frozenset[int] = frozenset()  # id() of the nodes a breakpoint names
        self._paths: dict[int, str] = {}
        self._index: dict[int, int] = {}  # id() -> the node's id in the status snapshots (pre-order)
        self._stepping = False
        self._paused: py_trees.behaviour.Behaviour | None = None
        self._pauses = 0  # how often the tree paused (tells a new pause from the last one)
        self._release = threading.Event()
        self._pending: dict[int, tuple[Any, Any, Any]] = {}  # id(old instance) -> (old, new, definition)
        self._built_from: weakref.WeakKeyDictionary[SubTreeInstance, SubtreeDef] = weakref.WeakKeyDictionary()  # swapped-in instance -> its def
        self.reload: dict[str, Any] | None = None  # the last reload: id, state, message, swapped, waiting
        self._listeners: list[Callable[[py_trees.behaviour.Behaviour | None], None]] = []
        self._runner: Runner | None = None
        self._declared: list[Any] = []  # the bus's queryables
        self._describe()
        for pattern in breakpoints:
            self.add_breakpoint(pattern)

    # -- the runner's side --------------------------------------------------------------------------
    def attach(self, runner: Runner) -> None:
        """Called by the runner once the tree is set up: every node gets its breakpoint check."""
        self._runner = runner
        for node in self.tree.root.iterate():
            self._wrap(node)
        self._declared = [self.bus.queryable(self.command_key, self._on_command, kind="command"),
                          self.bus.queryable(self.state_key, lambda _query: self._state_message())]
        self._publish()

    @property
    def runner(self) -> Runner:
        """The run attached (`attach`): the debugger holds and swaps only while one is."""
        if self._runner is None:
            raise RuntimeError("the debugger is not attached to a run")
        return self._runner

    def between_ticks(self) -> None:
        """A safe point: swap the reloaded instances that may be."""
        self._swap_ready()

    def detach(self) -> None:
        """The run ended: stop answering."""
        if self._runner is None:
            return
        self._runner = None
        self._publish()
        for entity in self._declared:
            entity.undeclare()
        self._declared = []

    def add_listener(self, fn: Callable[[py_trees.behaviour.Behaviour | None], None]) -> None:
        """Call `fn(node)` when the tree pauses before `node`, `fn(None)` when it goes on (tick thread)."""
        self._listeners = [*self._listeners, fn]

    @property
    def paused(self) -> py_trees.behaviour.Behaviour | None:
        """The node the tree is paused before, or None."""
        return self._paused

    def path_of(self, node: py_trees.behaviour.Behaviour) -> str:
        return self._paths.get(id(node), node.name)

    def _wrap(self, node: py_trees.behaviour.Behaviour) -> None:
        # py_trees has no per-node pre-tick callback (BT.CPP's setPreTickFunction): the node's `tick`
        # generator is wrapped on the instance, which is what its parent calls
        original = node.tick

        def tick() -> Iterator[py_trees.behaviour.Behaviour]:
            if node.status != Status.RUNNING and (self._stepping or id(node) in self._armed):
                self._hold(node)
            yield from original()

        node.tick = tick  # type: ignore[method-assign]  # the instance's tick, wrapped on purpose (above)

    def _hold(self, node: py_trees.behaviour.Behaviour) -> None:
        """Hold the tick before `node` starts until a step or resume (or the run must end: TickInterrupted
        from `Runner.idle` unwinds the tick, the node not started)."""
        with self._lock:
            self._release.clear()
            self._paused, self._stepping = node, False
            self._pauses += 1
        log.info("paused before %s", self.path_of(node))
        self._publish()
        for fn in self._listeners:
            fn(node)
        try:
            while not self._release.is_set():
                self._swap_ready()
                self.runner.idle()
        finally:
            with self._lock:
                self._paused = None
            self._publish()
            for fn in self._listeners:
                fn(None)

    # -- commands -----------------------------------------------------------------------------------
    def _on_command(self, msg: dict[str, Any] | None) -> dict[str, Any]:
        if msg is None or msg["op"] not in OPS:
            return messages.message("reply", ok=False, error=f"a debugger command's op is one of {', '.join(OPS)}")
        try:
            note = self.command(msg["op"], msg["args"], msg["client"])
        except ValueError as exc:
            return messages.message("reply", ok=False, error=str(exc))
        return messages.message("reply", ok=True, result={**self.state(), "note": note})

    def command(self, op: str, args: dict[str, Any], client: str = "") -> str:
        """Carry out one command (see the module docstring); what was done, or ValueError saying why not."""
        log.info("debugger command %s %s from %s", op, args or "", client or "?")
        node = args.get("node")
        if op in ("break", "clear") and node is not None and not isinstance(node, str):
            raise ValueError(f"{op}: the node must be a path or a name, got {node!r}")
        if op == "break":
            if not node:
                raise ValueError("break: which node? (its path as the view shows it, or its name)")
            return self.add_breakpoint(node)
        if op == "clear":
            if node is not None and node not in self.breakpoints and self.clear_node(node):
                return f"cleared the breakpoints on {node}"
            return self.clear_breakpoint(node)
        if op == "step":
            with self._lock:
                self._stepping = True
                paused = self._paused
                self._release.set()
            self._publish()
            return f"stepping from {self.path_of(paused)}" if paused else "pausing before the next node that starts"
        if op == "resume":
            return self.resume()
        if op == "reload":
            return self.start_reload()
        return "state"

    def add_breakpoint(self, pattern: str) -> str:
        named = [path for path in self._paths.values() if matches(path, pattern)]
        if not named:
            hint = did_you_mean(pattern.rsplit("/", 1)[-1], sorted({p.rsplit("/", 1)[-1] for p in self._paths.values()}))
            raise ValueError(f"break: no node '{pattern}' in tree {self.tree.name}{hint}")
        with self._lock:
            if pattern not in self.breakpoints:
                self.breakpoints.append(pattern)
        self._arm()
        self._publish()
        return f"breakpoint on {pattern} ({len(named)} node{'s' if len(named) > 1 else ''})"

    def clear_breakpoint(self, pattern: str | None = None) -> str:
        with self._lock:
            if pattern is None:
                self.breakpoints = []
            elif pattern in self.breakpoints:
                self.breakpoints.remove(pattern)
            else:
                raise ValueError(f"clear: no breakpoint '{pattern}' (set: {', '.join(self.breakpoints) or 'none'})")
        self._arm()
        self._publish()
        return f"cleared {pattern}" if pattern else "cleared every breakpoint"

    def clear_node(self, path: str) -> bool:
        """Remove every breakpoint that names the node at `path`; whether there was one."""
        with self._lock:
            kept = [p for p in self.breakpoints if not matches(path, p)]
            found, self.breakpoints = len(kept) < len(self.breakpoints), kept
        if found:
            self._arm()
            self._publish()
        return found

    def resume(self) -> str:
        with self._lock:
            self._stepping = False
            paused = self._paused
            self._release.set()
        self._publish()
        return f"resumed from {self.path_of(paused)}" if paused else "running (not paused)"

    # -- reload -------------------------------------------------------------------------------------
    def start_reload(self) -> str:
        """Read and build the files again in a thread of its own (not the ticking one); the outcome comes
        in the state (`reload`)."""
        request = uuid.uuid4().hex[:8]
        with self._lock:
            self.reload = {"id": request, "state": "checking", "message": "reading the tree's files again",
                           "changed": "", "swapped": [], "waiting": []}
        threading.Thread(target=self._prepare, args=(request,), name="debugger-reload", daemon=True).start()
        return f"reload {request}: checking"

    def _prepare(self, request: str) -> None:
        try:
            doc = self.reread()
            if doc.root != self.doc.root:
                raise TreeError([f"{doc.path}: the main tree's own nodes changed; a running tree reloads only "
                                 "its subtrees (restart the run to change the rest)"])
            board = self.tree.blackboard
            entries = {key: value for key, value in board.items() if "/" not in key[1:]}
            # built on what the board holds now: what the new nodes read must fit today's values
            new_tree = build_tree(doc, Overrides(entries, optional=entries), self.tree.context)
            pairs = list(self._pairs(self.tree.root, new_tree.root, doc))
            for old, new, _ in pairs:
                _adopt(old, new, board)
                new.setup_with_descendants()
        except TreeError as exc:
            self._reloaded(request, "refused", str(exc))
            return
        except Exception as exc:  # noqa: BLE001 - a node's factory or setup: refused, the tree goes on
            self._reloaded(request, "refused", f"building the reloaded subtrees failed: {type(exc).__name__}: {exc}")
            return
        with self._lock:
            if self.reload is None or self.reload["id"] != request:
                return  # a newer reload came meanwhile
            self._pending = {id(old): (old, new, definition) for old, new, definition in pairs}
        if not pairs:
            self._reloaded(request, "done", "no subtree changed")
            return
        names = sorted({definition.name for _, _, definition in pairs})
        with self._lock:  # the ticking thread swaps what it can at its next safe point, then tells
            changed = f"{', '.join(names)} changed"
            self.reload = {**self.reload, "state": "checked", "changed": changed, "message": changed}

    def _pairs(self, old: py_trees.behaviour.Behaviour, new: py_trees.behaviour.Behaviour,
               doc: TreeDoc) -> Iterator[tuple[SubTreeInstance, SubTreeInstance, SubtreeDef]]:
        """(old instance, new instance, new definition) for every instance whose definition changed, by a
        walk of both trees in step (the main tree's nodes are the same)."""
        if isinstance(old, SubTreeInstance):
            ref = old.args.params["ref"].value
            definition = doc.subtrees[ref]
            if definition != self._built_from.get(old, self.doc.subtrees.get(ref)):
                if not isinstance(new, SubTreeInstance):  # both built from the same main tree: cannot be
                    raise TreeError([f"{old.args.location}: the reloaded tree has no instance of '{ref}' here"])
                yield old, new, definition
                return
        for a, b in zip(old.children, new.children, strict=True):
            yield from self._pairs(a, b, doc)

    def _reloaded(self, request: str, state: str, message: str) -> None:
        with self._lock:
            if self.reload is None or self.reload["id"] != request:
                return
            self.reload = {**self.reload, "state": state, "message": message,
                           "waiting": [self.path_of(old) for old, _, _ in self._pending.values()]}
        (log.warning if state == "refused" else log.info)("reload %s %s: %s", request, state, message)
        self._publish()

    def _swap_ready(self) -> None:
        """Swap every pending instance that is safe to swap now (tick thread); tell what was swapped, and
        after a reload's first safe point what waits."""
        checked = self.reload is not None and self.reload["state"] == "checked"
        if not self._pending and not checked:
            return
        with self._lock:
            pending = list(self._pending.values())
        swapped = []
        for old, new, definition in pending:
            parent = old.parent
            if parent is None or old.status == Status.RUNNING or (
                    old.status != Status.INVALID and parent.status == Status.RUNNING):
                continue
            path = self.path_of(old)
            _replace_child(parent, old, new)
            self._built_from[new] = definition
            for node in new.iterate():
                self._wrap(node)
            swapped.append(path)
            with self._lock:
                self._pending.pop(id(old), None)
        if not swapped and not checked:
            return
        if swapped:
            self._describe()
            self.runner.tree_changed()
            log.info("reloaded %s", ", ".join(swapped))
        with self._lock:
            if self.reload is not None:
                done = self.reload["swapped"] + swapped
                waiting = [self.path_of(old) for old, _, _ in self._pending.values()]
                changed = self.reload["changed"]
                self.reload = {**self.reload, "swapped": done, "waiting": waiting,
                               "state": "waiting" if waiting else "done",
                               "message": f"{changed}: " + "; ".join(filter(None, [
                                   f"swapped {', '.join(done)}" if done else "",
                                   f"{', '.join(waiting)} keep the old nodes until started again" if waiting else ""]))}
        self._publish()

    # -- state --------------------------------------------------------------------------------------
    def _describe(self) -> None:
        nodes, table = describe(self.tree.root)
        self._paths = {id(node): row["path"] for node, row in zip(nodes, table, strict=True)}
        self._index = {id(node): row["id"] for node, row in zip(nodes, table, strict=True)}
        self._arm()

    def _arm(self) -> None:
        with self._lock:
            patterns = list(self.breakpoints)
        self._armed = frozenset(i for i, path in self._paths.items() if any(matches(path, p) for p in patterns))

    def state(self) -> dict[str, Any]:
        """What the view and the CLI show: the paused node, how many pauses so far, the breakpoints and the
        nodes they name (by snapshot id), whether a step is pending, the last reload; `running` false once
        the run ended."""
        with self._lock:
            paused = self._paused
            return {"tree": self.tree.name, "running": self._runner is not None,
                    "paused": self.path_of(paused) if paused is not None else None,
                    "paused_id": self._index.get(id(paused)) if paused is not None else None, "pauses": self._pauses,
                    "breakpoints": list(self.breakpoints),
                    "armed": sorted(self._index[i] for i in self._armed if i in self._index),
                    "stepping": self._stepping, "reload": self.reload}

    def _state_message(self) -> dict[str, Any]:
        return messages.message("reply", ok=True, result=self.state())

    def _publish(self) -> None:
        try:
            self.bus.put(self.state_key, self._state_message())
        except BusError as exc:
            log.warning("could not publish the debugger's state: %s", exc)


def _adopt(old: SubTreeInstance, new: SubTreeInstance, board: Any) -> None:
    """Give the new instance the old one's place on the running tree's blackboard: its caller's scope, its
    own key prefix (and its nested instances' below it), bindings to the same outer entries."""
    old_inner, new_inner = old.args.scope.prefix, new.args.scope.prefix
    old_outer, new_outer = old.outer_scope.prefix, new.outer_scope.prefix

    def moved(key: str) -> str:
        if key.startswith(new_inner):
            return old_inner + key[len(new_inner):]
        return old_outer + key[len(new_outer):] if key.startswith(new_outer) else key

    scopes = {id(args.scope): args.scope for node in new.iterate()
              if isinstance(args := getattr(node, "args", None), NodeArgs)}
    for scope in scopes.values():
        scope.board, scope.prefix = board, moved(scope.prefix)
        scope.bindings = {port: moved(key) for port, key in scope.bindings.items()}
    new.args.outer_scope = old.args.outer_scope


def _replace_child(parent: Any, old: Any, new: Any) -> None:
    """Put `new` where `old` is, in place (a composite paused mid-tick iterates its very `children` list),
    and in every other reference the parent holds to it (a Decorator's `decorated`, a Switch's cases,
    `current_child`)."""
    parent.children[parent.children.index(old)] = new
    for name, value in vars(parent).items():
        if value is old:
            setattr(parent, name, new)
        elif isinstance(value, dict):
            for key, item in value.items():
                if item is old:
                    value[key] = new
        elif isinstance(value, list) and value is not parent.children:
            value[:] = [new if item is old else item for item in value]
    new.parent, old.parent = parent, None
