"""The zenoh bus: one session per process, the project's key expressions, JSON messages.

Peer mode by default. With no endpoints and no config file the bus stays on this machine: every process
listens on the loopback hub `tcp/127.0.0.1:7447` (the first to start gets it) and on a loopback port of
its own, connects to the hub, and the peers meet through zenoh's gossip. Otherwise they meet through
`connect` / `listen` endpoints such as `tcp/192.168.1.10:7447`, and by multicast scouting only when it is
asked for; zenoh's own JSON5 config file (TLS, access control, routers) is passed through and the
explicit options are applied on top of it. docs/security.md says who may do what on the bus. `LocalBus` has the
same methods without zenoh, for tests and single-process runs.

Keys, under a prefix (default `cobot/<robot>`, robot `xarm6`), are listed by `Keys`; docs/bus.md has the
messages. Subscribers get decoded, validated message dicts: a malformed message is dropped with a warning.
"""

from __future__ import annotations

import json
import logging
import os
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from ..util.errors import UserError
from . import messages

DEFAULT_ROBOT = "xarm6"
LOCAL_HUB = "tcp/127.0.0.1:7447"  # where the processes of one machine meet by default (zenoh's own port)
log = logging.getLogger("bt_runtime.bus")

Message = dict[str, Any]
Callback = Callable[[Message], None]
Handler = Callable[[Message | None], Message | None]
Admit = Callable[[int, bytes | None], str | None]  # (payload size, attachment) -> a refusal, or None

_KEY_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-]+")


def key_chunk(name: str) -> str:
    """`name` made safe as one key-expression chunk (no `/`, `*`, `$`, `?`, `#`, spaces)."""
    return _KEY_UNSAFE.sub("_", name).strip("_") or "_"


class Keys:
    """The key expressions of one robot cell."""

    def __init__(self, prefix: str):
        self.prefix = prefix.strip("/")
        self.state = f"{self.prefix}/state"
        self.vision_objects = f"{self.prefix}/vision/objects"
        self.hri_request = f"{self.prefix}/hri/request"
        self.hri_response = f"{self.prefix}/hri/response"
        self.command = f"{self.prefix}/driver/command"
        self.heartbeat = f"{self.prefix}/driver/heartbeat"
        self.driver_alive = f"{self.prefix}/driver/alive"  # the driver's liveliness token
        self.lease_holder = f"{self.prefix}/driver/holder"  # /<lease id>: the lease holder's liveliness token
        self.all_status = self.bt_status("*")
        # topics where each message replaces the last: under congestion an old one may be dropped; on the
        # others (tree status, HRI, ...) every message counts and the publisher waits instead
        self.streams = frozenset((self.state, self.vision_objects, self.heartbeat))

    def bt_status(self, tree: str) -> str:
        """Status snapshots of tree `tree` (`*` for every tree)."""
        return f"{self.prefix}/bt/{tree if tree == '*' else key_chunk(tree)}/status"


@dataclass
class BusConfig:
    """How to join the bus. `prefix` defaults to `cobot/<robot>`."""

    robot: str = DEFAULT_ROBOT
    prefix: str | None = None
    mode: str | None = None  # None: the config file's, else peer
    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    config_file: str | None = None
    multicast: bool | None = None  # None: off, unless the config file turns it on

    @property
    def keys(self) -> Keys:
        return Keys(self.prefix or f"cobot/{key_chunk(self.robot)}")

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> BusConfig:
        """From a mapping with the option names `bus_cli.add_bus_arguments` uses (missing ones: defaults)."""
        return cls(robot=options.get("robot_name") or DEFAULT_ROBOT, prefix=options.get("prefix"),
                   mode=options.get("mode"), connect=list(options.get("connect") or []),
                   listen=list(options.get("listen") or []), config_file=options.get("zenoh_config"),
                   multicast=options.get("multicast"))

    def zenoh_config(self) -> zenoh.Config:
        if self.config_file:
            if not os.path.isfile(self.config_file):
                raise UserError(f"zenoh config file '{self.config_file}' does not exist")
            try:
                conf = zenoh.Config.from_file(self.config_file)
            except zenoh.ZError as exc:
                raise UserError(f"zenoh config file '{self.config_file}': {exc}") from None
        else:
            conf = zenoh.Config()
        settings: dict[str, Any] = {} if self.mode is None and self.config_file else {"mode": self.mode or "peer"}
        if not (self.connect or self.listen or self.config_file):  # this machine only
            settings.update({"listen/endpoints": [LOCAL_HUB, "tcp/127.0.0.1:0"], "listen/exit_on_failure": False,
                             "connect/endpoints": [LOCAL_HUB]})
        if self.connect:
            settings["connect/endpoints"] = self.connect
        if self.listen:
            settings["listen/endpoints"] = self.listen
        if self.multicast is not None or not self.config_file:
            settings["scouting/multicast/enabled"] = bool(self.multicast)
        for key, value in settings.items():
            try:
                conf.insert_json5(key, json.dumps(value))
            except zenoh.ZError as exc:
                raise UserError(f"bad bus setting {key}={value!r}: {exc}") from None
        return conf


class _Declared:
    """A subscription or queryable; `undeclare()` ends it (once) and forgets it."""

    def __init__(self, registry: list[_Declared], entry: Any, key: str = ""):
        self._registry = registry
        self._entry = entry
        self.key = key  # the key a token was declared on
        registry.append(self)

    def undeclare(self) -> None:
        if self in self._registry:
            self._registry.remove(self)
            if hasattr(self._entry, "undeclare"):
                self._entry.undeclare()


class BusError(Exception):
    """The bus cannot carry a message (the session is closed, or zenoh refused)."""


class BusTimeout(BusError):
    """No valid reply to a query within its timeout."""


def _guarded(callback: Callable[..., Any], key: str) -> Callable[..., Any]:
    """A callback that logs its exceptions instead of raising them into zenoh's threads."""
    def call(*args: Any) -> Any:
        try:
            return callback(*args)
        except Exception:
            log.exception("handler for %s failed", key)
        return None
    return call


def _direct(callback: Callable[[Any], Any]) -> zenoh.handlers.Callback[Any]:
    """Run `callback` in zenoh's own receiving thread. zenoh-python's default hands every sample to an
    extra Python thread: a thread switch per message (p99 latency) and a non-daemon thread that keeps a
    process whose session was not closed from exiting. Callbacks here must not block or query the bus."""
    return zenoh.handlers.Callback(callback, indirect=False)


class Bus:
    """A zenoh session with JSON message helpers. Use as a context manager or call `close()`."""

    def __init__(self, config: BusConfig | None = None):
        self.config = config or BusConfig()
        self.keys = self.config.keys
        # On this machine only, the process that holds the hub also connects to it, to itself: zenoh refuses
        # that and logs an ERROR on every retry (every 4 s of `make demo`). That refusal is the design, so
        # those connection messages are silenced there; with configured endpoints every error shows.
        local = not (self.config.connect or self.config.listen or self.config.config_file)
        zenoh.init_log_from_env_or(f"error{',zenoh_transport::unicast::establishment::open=off' if local else ''}")
        try:
            self._session = zenoh.open(self.config.zenoh_config())
        except zenoh.ZError as exc:
            endpoints = ", ".join(self.config.listen + self.config.connect) or "default endpoints"
            raise UserError(f"cannot join the zenoh bus ({endpoints}): {exc}") from None
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._lock = threading.Lock()
        self._entities: list[Any] = []

    def put(self, key: str, msg: Message | bytes) -> None:
        """Publish a message dict (or already encoded bytes) on `key` (a declared, express publisher that
        drops under congestion only on stream topics); BusError when the bus cannot."""
        try:
            pub = self._publishers.get(key)
            if pub is None:
                with self._lock:
                    pub = self._publishers.get(key) or self._session.declare_publisher(
                        key, express=True, congestion_control=zenoh.CongestionControl.DROP
                        if key in self.keys.streams else zenoh.CongestionControl.BLOCK)
                    self._publishers[key] = pub
            pub.put(msg if isinstance(msg, bytes) else messages.encode(msg))
        except zenoh.ZError as exc:
            raise BusError(f"cannot publish on {key}: {exc}") from None

    def subscribe(self, key: str, callback: Callback, kind: str | None = None) -> Any:
        """Call `callback(msg)` (in a zenoh thread) for each valid message on `key` (may hold wildcards)."""
        guarded = _guarded(callback, key)

        def on_sample(sample: zenoh.Sample) -> None:
            msg = messages.read(sample.payload.to_bytes(), str(sample.key_expr), kind)
            if msg is not None:
                guarded(msg)
        return _Declared(self._entities, self._session.declare_subscriber(key, _direct(on_sample)))

    def queryable(self, key: str, handler: Handler, kind: str | None = None, admit: Admit | None = None) -> Any:
        """Answer queries on `key` with `handler(msg or None) -> reply message or None (no reply)`.

        A malformed query payload gets a `reply` with ok false (and a warning), so the asker need not
        wait for its timeout. `admit(size, attachment)`, when given, sees the payload's size and the
        query's attachment before anything is decoded and may refuse (a reason: the reply's error)."""
        guarded = _guarded(handler, key)

        def on_query(query: zenoh.Query) -> None:
            msg = None
            if query.payload is not None:
                payload = query.payload.to_bytes()
                refusal = None if admit is None else admit(
                    len(payload), None if query.attachment is None else query.attachment.to_bytes())
                if refusal is not None:
                    query.reply(query.key_expr, messages.encode(messages.message("reply", ok=False, error=refusal)))
                    return
                msg, error = messages.read_explained(payload, str(query.key_expr), kind)
                if msg is None:
                    query.reply(query.key_expr, messages.encode(
                        messages.message("reply", ok=False, error=f"malformed {kind or 'message'} on {key}: {error}")))
                    return
            reply = guarded(msg)
            if reply is not None:
                query.reply(query.key_expr, reply if isinstance(reply, bytes) else messages.encode(reply))
        return _Declared(self._entities, self._session.declare_queryable(key, _direct(on_query)))

    def declare_token(self, key: str) -> Any:
        """Announce this session on `key` (a zenoh liveliness token) until undeclared or the session ends."""
        return _Declared(self._entities, self._session.liveliness().declare_token(key))

    def watch_presence(self, key: str, callback: Callable[[str, bool], None]) -> Any:
        """Call `callback(key, alive)` (in a zenoh thread) when a token on `key` appears (also one already
        there) or goes: undeclared, its session closed, or the link to it lost (zenoh notices a closed
        connection at once, a silent link after its transport lease)."""
        guarded = _guarded(callback, key)

        def on_sample(sample: zenoh.Sample) -> None:
            guarded(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
        return _Declared(self._entities, self._session.liveliness().declare_subscriber(
            key, _direct(on_sample), history=True))

    def query(self, key: str, msg: Message | bytes | None = None, timeout: float = 1.0, kind: str | None = None,
              every: bool = False, attachment: bytes | None = None) -> list[Message]:
        """Ask `key` with a message dict (or already encoded bytes) and `attachment` beside it; the valid
        replies (all queryables with `every`, else the best one). Raises BusTimeout when none came within
        `timeout` seconds, BusError when the bus cannot ask."""
        options: dict[str, Any] = {"timeout": timeout}
        if msg is not None:
            options["payload"] = msg if isinstance(msg, bytes) else messages.encode(msg)
        if attachment is not None:
            options["attachment"] = attachment
        if every:
            options["target"] = zenoh.QueryTarget.ALL
            options["consolidation"] = zenoh.ConsolidationMode.NONE
        replies = []
        try:
            for reply in self._session.get(key, **options):
                if reply.ok is not None:
                    got = messages.read(reply.ok.payload.to_bytes(), str(reply.ok.key_expr), kind)
                    if got is not None:
                        replies.append(got)
        except zenoh.ZError as exc:
            raise BusError(f"cannot query {key}: {exc}") from None
        if not replies:
            raise BusTimeout(f"no reply on {key} within {timeout:g} s")
        return replies

    def close(self) -> None:
        for entity in list(self._entities):
            entity.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        self._entities.clear()
        self._publishers.clear()
        self._session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class LocalBus:
    """`Bus` in one process, without zenoh: messages go through the same encode/validate path and are
    delivered synchronously in the caller's thread. Key matching is zenoh's."""

    def __init__(self, config: BusConfig | None = None):
        self.config = config or BusConfig()
        self.keys = self.config.keys
        self._subscribers: list[_Declared] = []
        self._queryables: list[_Declared] = []
        self._tokens: list[_Declared] = []
        self._watchers: list[_Declared] = []

    def _presence(self, key: str, alive: bool) -> None:
        target = zenoh.KeyExpr(key)
        for expr, callback in [d._entry for d in self._watchers]:
            if expr.intersects(target):
                callback(key, alive)

    def declare_token(self, key: str) -> _Declared:
        bus = self

        class Token:
            def undeclare(self) -> None:
                bus._presence(key, False)
        token = _Declared(self._tokens, Token(), key)
        self._presence(key, True)
        return token

    def watch_presence(self, key: str, callback: Callable[[str, bool], None]) -> _Declared:
        watcher = _Declared(self._watchers, (zenoh.KeyExpr(key), _guarded(callback, key)))
        for token in self._tokens:
            if zenoh.KeyExpr(key).intersects(zenoh.KeyExpr(token.key)):
                callback(token.key, True)
        return watcher

    def put(self, key: str, msg: Message | bytes) -> None:
        payload = msg if isinstance(msg, bytes) else messages.encode(msg)
        target = zenoh.KeyExpr(key)
        for expr, callback in [d._entry for d in self._subscribers]:
            if expr.intersects(target):
                callback(key, payload)

    def subscribe(self, key: str, callback: Callback, kind: str | None = None) -> _Declared:
        guarded = _guarded(callback, key)

        def on_sample(sample_key: str, payload: bytes) -> None:
            msg = messages.read(payload, sample_key, kind)
            if msg is not None:
                guarded(msg)
        return _Declared(self._subscribers, (zenoh.KeyExpr(key), on_sample))

    def queryable(self, key: str, handler: Handler, kind: str | None = None, admit: Admit | None = None) -> _Declared:
        return _Declared(self._queryables, (zenoh.KeyExpr(key), kind, _guarded(handler, key), admit))

    def query(self, key: str, msg: Message | bytes | None = None, timeout: float = 1.0, kind: str | None = None,
              every: bool = False, attachment: bytes | None = None) -> list[Message]:
        target = zenoh.KeyExpr(key)
        replies = []
        payload = msg if msg is None or isinstance(msg, bytes) else messages.encode(msg)
        for expr, query_kind, handler, admit in [d._entry for d in self._queryables]:
            if not expr.intersects(target):
                continue
            refusal = None if admit is None or payload is None else admit(len(payload), attachment)
            request = error = None
            if payload is not None and refusal is None:
                request, error = messages.read_explained(payload, key, query_kind)
            if error is not None:
                refusal = f"malformed {query_kind or 'message'} on {expr}: {error}"  # as Bus.queryable answers
            reply = messages.message("reply", ok=False, error=refusal) if refusal else handler(request)
            got = None if reply is None else messages.read(
                reply if isinstance(reply, bytes) else messages.encode(reply), str(expr), kind)
            if got is not None:
                replies.append(got)
                if not every:
                    break
        if not replies:
            raise BusTimeout(f"no reply on {key}")
        return replies

    def close(self) -> None:
        for entries in (self._subscribers, self._queryables, self._tokens, self._watchers):
            entries.clear()

    def __enter__(self) -> LocalBus:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
