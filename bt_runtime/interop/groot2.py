"""Watching a running tree in Groot2: the monitoring protocol BehaviorTree.CPP's `Groot2Publisher` serves.

A ZeroMQ REP socket on PORT answers multipart requests whose first part is the 6-byte header
(protocol id 2, request type, 32-bit request id, little-endian); every reply starts with the same
header plus the 16-byte id of this tree:

- FULLTREE ('T'): the tree as BT.CPP 4 XML, one `<BehaviorTree _fullpath=...>` per subtree instance,
  every node with its `_uid`, and the node models;
- STATUS ('S'): for every node its uid (uint16) and status (uint8: 0 idle, 1 running, 2 success,
  3 failure, 10 + the last status once a node was reset);
- BLACKBOARD ('B', second part "name;name"): MessagePack of {instance: {entry: value}}, the main tree
  by its name and subtree instances by their `_fullpath`.

Hooks (Groot2 PRO) reach the run's debugger (bt_runtime.run.debugger, `run --publish --debug`):
- HOOK_INSERT ('I', second part a JSON hook or a list of them: uid, position, mode, enabled, once): a
  breakpoint before the node starts (position 0 PRE, mode 0 BREAKPOINT; the others are refused: no
  breakpoint after a tick, no node replacement), on the node's path (so nodes that share a path share it);
  `enabled: false` removes it;
- HOOK_REMOVE ('R', {uid, position}): removes every breakpoint that names the node (also one set by name); REMOVE_ALL_HOOKS ('A') and DISABLE_ALL_HOOKS ('X', what BT.CPP sends
  when Groot2 goes silent) remove every breakpoint and let a paused tree go on;
- BREAKPOINT_REACHED ('N'): published on the PUB socket on PORT+1 when the tree pauses: the header and
  the node's uid as text, as BT.CPP sends it;
- BREAKPOINT_UNLOCK ('U', {uid, desired_status, position, remove_when_done}): go on from the node the tree
  is paused before (`remove_when_done` also removes the breakpoint); forcing the node's result
  (desired_status SUCCESS or FAILURE) is refused: bt-runtime runs the node;
- HOOKS_DUMP ('D'): the breakpoints as BT.CPP's hooks, one per node they name.
A bt-runtime breakpoint stops only a node about to start; BT.CPP's PRE hook also stops every tick of a
running node. Without a debugger, inserting a hook is answered with an error and the lists are empty.
When the debugger swaps a reloaded subtree in, the tree is described again under a new tree id (in
every reply's header), from which Groot2 asks for the full tree again.

Both listen on 127.0.0.1 unless given another address (`run --groot2-listen`), with no authentication.
The sockets are `zmtp.ZmtpServer`'s, which bounds each request's size and time and the connections; a
request that cannot be answered (not UTF-8, a failure reading the blackboard) gets an error reply.
The tick thread only copies the statuses into a prepared buffer; the server's thread answers requests.
"""

from __future__ import annotations

import json
import logging
import os
import struct
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any

import msgpack
import py_trees
from py_trees.common import Status

from ..core.registry import REGISTRY
from ..nodes.core import SubTreeInstance
from ..observe.recorder import preorder
from ..tree.btcpp_xml import FORMAT
from ..util.errors import UserError
from ..util.jsonsafe import to_jsonable
from .btcpp_write import NotExpressible, document_text, node_element, tree_nodes_model
from .zmtp import ZmtpServer

if TYPE_CHECKING:
    from ..core.blackboard import Scope
    from ..core.context import Context
    from ..tree.loader import LoadedTree

log = logging.getLogger("bt_runtime.interop.groot2")

DEFAULT_PORT = 1667  # BT.CPP's default
PROTOCOL = 2
HEADER = struct.Struct("<BBI")  # protocol, request type, request id
FULLTREE, STATUS, BLACKBOARD = b"T", b"S", b"B"
HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_REACHED, BREAKPOINT_UNLOCK = b"I", b"R", b"N", b"U"
HOOKS_DUMP, REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS = b"D", b"A", b"X"
HOOK_REQUESTS = (HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK, HOOKS_DUMP, REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS)
IDLE, IDLE_FROM = 0, 10
CODES = {Status.INVALID: IDLE, Status.RUNNING: 1, Status.SUCCESS: 2, Status.FAILURE: 3}
LOOPBACK = "127.0.0.1"


class Groot2Publisher:
    """Runner observer serving the tree to Groot2 on `host`:`port` (and `port`+1), with the breakpoints of
    `debugger` when given. Binds when constructed, so a port in use is a UserError before the run starts."""

    def __init__(self, tree: LoadedTree, port: int = DEFAULT_PORT, host: str = LOOPBACK,
                 debugger: Any = None):
        if not 0 < port < 65535:
            raise UserError(f"--groot2 {port}: the port must be 1 to 65534 (the next one is used too)")
        self.port = port
        self.board = tree.blackboard
        self.debugger = debugger
        self._describe(tree)
        self._server = ZmtpServer(self.answer)
        if debugger is not None:
            debugger.add_listener(self._on_pause)
        for kind, p in (("REP", port), ("PUB", port + 1)):
            try:
                self._server.bind(host, p, kind)
            except OSError as exc:
                self._server.close()
                raise UserError(f"--groot2 {port}: cannot listen on {host}:{p}: {exc.strerror or exc}") from None

    def _describe(self, tree: LoadedTree) -> None:
        nodes = [node for node, _ in preorder(tree.root)]
        self.instances: dict[str, Scope | None] = {tree.name: None}  # blackboard name -> scope (None: the root)
        self.xml = self._tree_xml(tree, nodes)
        self._buffer = bytearray(3 * len(nodes))
        for i in range(len(nodes)):
            struct.pack_into("<HB", self._buffer, 3 * i, i + 1, IDLE)
        self._codes = [IDLE] * len(nodes)
        self._statuses = [Status.INVALID] * len(nodes)
        self.status = bytes(self._buffer)
        self.nodes = nodes
        self.tree_id = os.urandom(16)

    # -- runner observer -----------------------------------------------------------------------------
    def start(self, tree: LoadedTree, context: Context) -> None:
        self._server.start()

    def tree_changed(self, tree: LoadedTree) -> None:
        """A subtree was swapped in (bt_runtime.run.debugger): the tree described again, under a new tree id."""
        self._describe(tree)
        self.tick(tree, 0, 0.0)

    def tick(self, tree: LoadedTree, tick_count: int, now: float) -> None:
        self._copy_statuses()

    def _copy_statuses(self) -> None:
        """Copy the changed statuses into the status buffer (a reset node shows 10 + its last status)."""
        statuses, codes, buffer = self._statuses, self._codes, self._buffer
        changed = False
        for i, node in enumerate(self.nodes):
            status = node.status
            if status is statuses[i]:
                continue
            statuses[i] = status
            code, last = CODES[status], codes[i]
            if code == IDLE and last:
                code = last if last >= IDLE_FROM else IDLE_FROM + last
            codes[i] = code
            buffer[3 * i + 2] = code
            changed = True
        if changed:
            self.status = bytes(buffer)

    def stop(self, tree: LoadedTree, status: Status) -> None:
        self.tick(tree, 0, 0.0)
        self.close()

    def close(self) -> None:
        """Stop serving and release the ports."""
        self._server.close()

    # -- the tree as BT.CPP XML, with uids -----------------------------------------------------------
    def _tree_xml(self, tree: LoadedTree, nodes: list[py_trees.behaviour.Behaviour]) -> str:
        uids = {id(node): i + 1 for i, node in enumerate(nodes)}
        root = ET.Element("root", {"BTCPP_format": FORMAT})
        main = ET.SubElement(root, "BehaviorTree", {"ID": tree.name, "_fullpath": ""})

        def add(node: py_trees.behaviour.Behaviour, parent: ET.Element) -> None:
            element = self._element(node)
            element.set("_uid", str(uids[id(node)]))
            parent.append(element)
            if isinstance(node, SubTreeInstance):
                path = node.args.scope.prefix.strip("/")
                self.instances[path] = node.args.scope
                element.set("_fullpath", path)
                instance = ET.SubElement(root, "BehaviorTree", {"ID": element.attrib["ID"], "_fullpath": path})
                add(node.decorated, instance)
                return
            for child in node.children:
                add(child, element)

        add(tree.root, main)
        try:
            models = tree_nodes_model(REGISTRY, getattr(tree, "doc", None))
        except NotExpressible:  # the subtrees' and the main tree's models: Groot2 draws the tree without them
            models = tree_nodes_model(REGISTRY)
        root.append(models)
        return document_text(root)

    @staticmethod
    def _element(node: py_trees.behaviour.Behaviour) -> ET.Element:
        spec = REGISTRY.get(getattr(node, "node_type", ""))
        if spec is None:  # a behaviour not built from a tree file
            return ET.Element(type(node).__name__, {"name": node.name})
        try:
            return node_element(spec, getattr(node, "yaml_params", {}), node.name, getattr(node, "location", ""))
        except NotExpressible:  # shown as our own node type: Groot2 only draws it
            return ET.Element(spec.type, {"name": node.name})

    # -- the server ----------------------------------------------------------------------------------
    def answer(self, request: list[bytes]) -> list[bytes]:
        """`reply`, or an error reply naming what failed: the server goes on either way."""
        try:
            return self.reply(request)
        except Exception as exc:  # a request must not end the server
            log.warning("a Groot2 request failed: %s: %s", type(exc).__name__, exc)
            return [b"error", f"the request failed: {type(exc).__name__}: {exc}".encode()]

    def reply(self, request: list[bytes]) -> list[bytes]:
        """The reply parts to one request (an error reply is ["error", message])."""
        if not request or len(request[0]) != HEADER.size:
            return [b"error", b"wrong request header"]
        _, kind, request_id = HEADER.unpack(request[0])
        header = HEADER.pack(PROTOCOL, kind, request_id) + self.tree_id
        kind = bytes([kind])
        if kind == FULLTREE:
            return [header, self.xml.encode()]
        if kind == STATUS:
            return [header, self.status]
        if kind == BLACKBOARD:
            if len(request) != 2:
                return [b"error", b"must be 2 parts message"]
            try:
                names = request[1].decode()
            except UnicodeDecodeError:
                return [b"error", b"the blackboard names are not UTF-8"]
            return [header, msgpack.packb(self.blackboards(names.split(";")))]
        if kind in HOOK_REQUESTS:
            return self._hook_request(kind, request, header)
        return [b"error", b"Request not recognized"]

    # -- hooks: the debugger's breakpoints -----------------------------------------------------------
    def _hook_request(self, kind: bytes, request: list[bytes], header: bytes) -> list[bytes]:
        debugger = self.debugger
        if kind == HOOKS_DUMP:
            uids = [] if debugger is None else [i + 1 for i in debugger.state()["armed"]]
            return [header, json.dumps([{"enabled": True, "uid": uid, "mode": 0, "once": False,
                                         "desired_status": "SKIPPED", "position": 0} for uid in uids]).encode()]
        if kind in (REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS):
            if debugger is not None:
                debugger.clear_breakpoint()
                debugger.resume()
            return [header]
        if debugger is None:
            if kind == HOOK_INSERT:
                return [b"error", b"bt-runtime takes breakpoints only from a run with --publish --debug"]
            return [b"error", b"Node ID not found"]
        if len(request) != 2:
            return [b"error", b"must be 2 parts message"]
        try:
            hooks = json.loads(request[1])
            hooks = hooks if isinstance(hooks, list) else [hooks]
            for hook in hooks:
                problem = self._hook(kind, hook)
                if problem:
                    return [b"error", problem.encode()]
        except (ValueError, TypeError, KeyError) as exc:
            return [b"error", f"a malformed hook: {type(exc).__name__}: {exc}".encode()]
        return [header]

    def _hook(self, kind: bytes, hook: dict[str, Any]) -> str | None:
        """Carry out one hook request (HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK); a problem, or None."""
        uid = hook["uid"]
        if not isinstance(uid, int) or not 0 < uid <= len(self.nodes):
            return "Node ID not found"
        node, debugger = self.nodes[uid - 1], self.debugger
        path = debugger.path_of(node)
        if int(hook["position"]) != 0:
            return "bt-runtime breaks only before a node starts (position 0, PRE)"
        if kind == HOOK_INSERT:
            if int(hook["mode"]) != 0:
                return "bt-runtime does not replace nodes (mode 1): only breakpoints (mode 0)"
            if hook.get("enabled", True):
                debugger.add_breakpoint(path)
            else:
                debugger.clear_node(path)
            return None
        if kind == HOOK_REMOVE:
            return None if debugger.clear_node(path) else "Node ID not found"
        if debugger.paused is not node:
            return "Node ID not found"
        if hook["desired_status"] in ("SUCCESS", "FAILURE"):
            return "bt-runtime does not force a node's result: unlock with SKIPPED, and the node runs"
        if hook["remove_when_done"]:
            debugger.clear_node(path)
        debugger.resume()
        return None

    def _on_pause(self, node: py_trees.behaviour.Behaviour | None) -> None:
        """BREAKPOINT_REACHED with the node's uid, when the tree pauses before it (the statuses copied first:
        a STATUS request it prompts sees the tree as it paused)."""
        if node is None:
            return
        self._copy_statuses()
        uid = next((i + 1 for i, known in enumerate(self.nodes) if known is node), None)
        if uid is not None:
            self._server.publish([HEADER.pack(PROTOCOL, BREAKPOINT_REACHED[0], int.from_bytes(os.urandom(4), "little")),
                                  str(uid).encode()])

    def blackboards(self, names: list[str]) -> dict[str, dict[str, Any]]:
        """The entries of the named instances: their own, and the ports bound to their caller's."""
        entries = list(self.board.items())
        out = {}
        for name in names:
            if name not in self.instances:
                continue
            scope = self.instances[name]
            prefix = scope.prefix if scope is not None else "/"
            local = {key[len(prefix):]: value for key, value in entries
                     if key.startswith(prefix) and "/" not in key[len(prefix):]}
            if scope is not None:
                local.update({port: self.board.get(key) for port, key in scope.bindings.items()
                              if self.board.exists(key)})
            out[name] = to_jsonable(local)
        return out
