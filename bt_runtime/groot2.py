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

Hooks (breakpoints and node replacement, Groot2 PRO) need a pre-tick callback py_trees does not offer:
inserting one is answered with an error, and the requests that list or clear hooks see none. A PUB
socket on PORT+1 is bound as BT.CPP does (breakpoint notifications), and stays silent.

Both listen on 127.0.0.1 unless given another address (`run --groot2-listen`), with no authentication.
The sockets are `zmtp.ZmtpServer`'s, which bounds each request's size and time and the connections; a
request that cannot be answered (not UTF-8, a failure reading the blackboard) gets an error reply.
The tick thread only copies the statuses into a prepared buffer; the server's thread answers requests.
"""

from __future__ import annotations

import logging
import os
import struct
import xml.etree.ElementTree as ET

import msgpack
import py_trees
from py_trees.common import Status

from .btcpp_write import NotExpressible, document_text, node_element, tree_nodes_model
from .btcpp_xml import FORMAT
from .errors import UserError
from .jsonsafe import to_jsonable
from .nodes.core import SubTreeInstance
from .recorder import preorder
from .registry import REGISTRY
from .zmtp import ZmtpServer

log = logging.getLogger("bt_runtime.groot2")

DEFAULT_PORT = 1667  # BT.CPP's default
PROTOCOL = 2
HEADER = struct.Struct("<BBI")  # protocol, request type, request id
FULLTREE, STATUS, BLACKBOARD = b"T", b"S", b"B"
HOOK_INSERT, HOOK_REMOVE, BREAKPOINT_UNLOCK = b"I", b"R", b"U"
HOOKS_DUMP, REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS = b"D", b"A", b"X"
IDLE, IDLE_FROM = 0, 10
CODES = {Status.INVALID: IDLE, Status.RUNNING: 1, Status.SUCCESS: 2, Status.FAILURE: 3}
LOOPBACK = "127.0.0.1"


class Groot2Publisher:
    """Runner observer serving the tree to Groot2 on `host`:`port` (and `port`+1). Binds when constructed,
    so a port in use is a UserError before the run starts."""

    def __init__(self, tree: py_trees.trees.BehaviourTree, port: int = DEFAULT_PORT, host: str = LOOPBACK):
        if not 0 < port < 65535:
            raise UserError(f"--groot2 {port}: the port must be 1 to 65534 (the next one is used too)")
        self.port = port
        self.nodes = [node for node, _ in preorder(tree.root)]
        self.instances: dict[str, object] = {tree.name: None}  # blackboard name -> scope (None: the root)
        self.board = tree.blackboard
        self.xml = self._tree_xml(tree)
        self._buffer = bytearray(3 * len(self.nodes))
        for i in range(len(self.nodes)):
            struct.pack_into("<HB", self._buffer, 3 * i, i + 1, IDLE)
        self._codes = [IDLE] * len(self.nodes)
        self._statuses = [Status.INVALID] * len(self.nodes)
        self.status = bytes(self._buffer)
        self.tree_id = os.urandom(16)
        self._server = ZmtpServer(self.answer)
        for kind, p in (("REP", port), ("PUB", port + 1)):
            try:
                self._server.bind(host, p, kind)
            except OSError as exc:
                self._server.close()
                raise UserError(f"--groot2 {port}: cannot listen on {host}:{p}: {exc.strerror or exc}") from None

    # -- runner observer -----------------------------------------------------------------------------
    def start(self, tree, context) -> None:
        self._server.start()

    def tick(self, tree, tick_count: int, now: float) -> None:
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

    def stop(self, tree, status) -> None:
        self.tick(tree, 0, 0.0)
        self.close()

    def close(self) -> None:
        """Stop serving and release the ports."""
        self._server.close()

    # -- the tree as BT.CPP XML, with uids -----------------------------------------------------------
    def _tree_xml(self, tree) -> str:
        uids = {id(node): i + 1 for i, node in enumerate(self.nodes)}
        root = ET.Element("root", {"BTCPP_format": FORMAT})
        main = ET.SubElement(root, "BehaviorTree", {"ID": tree.name, "_fullpath": ""})

        def add(node, parent: ET.Element) -> None:
            element = self._element(node)
            element.set("_uid", str(uids[id(node)]))
            parent.append(element)
            if isinstance(node, SubTreeInstance):
                path = node.args.scope.prefix.strip("/")
                self.instances[path] = node.args.scope
                element.set("_fullpath", path)
                instance = ET.SubElement(root, "BehaviorTree", {"ID": element.get("ID"), "_fullpath": path})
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
    def _element(node) -> ET.Element:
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
        if kind == HOOKS_DUMP:
            return [header, b"[]"]
        if kind in (REMOVE_ALL_HOOKS, DISABLE_ALL_HOOKS):
            return [header]
        if kind == HOOK_INSERT:
            return [b"error", b"bt-runtime does not support hooks (breakpoints, node replacement)"]
        if kind in (HOOK_REMOVE, BREAKPOINT_UNLOCK):
            return [b"error", b"Node ID not found"]
        return [b"error", b"Request not recognized"]

    def blackboards(self, names: list[str]) -> dict[str, dict]:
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
