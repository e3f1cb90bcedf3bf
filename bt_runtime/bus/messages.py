"""The bus message schema (JSON, versioned): encode, decode and validate.

Every message is a JSON object with `v` (schema version, currently 1) and `kind`, plus the fields of its
kind listed in `SCHEMA` (docs/bus.md documents them). A receiver accepts any version it knows, ignores
fields it does not know (so a newer sender can add fields without breaking older monitors), and drops a
malformed message with a warning: `read` never raises.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..util.logthrottle import ThrottledWarning

VERSION = 1
SUPPORTED_VERSIONS = frozenset({1})
HRI_ANSWERS = ("confirm", "refuse")
STATUSES = ("INVALID", "RUNNING", "SUCCESS", "FAILURE")
MAX_PAYLOAD_BYTES = 32 * 2**20  # a long trajectory at 100 Hz is a few MB
MAX_INT = 2**63  # larger integers are refused: no field needs them, and beyond 1.8e308 a float cannot hold one

log = logging.getLogger("bt_runtime.bus")


class MessageError(ValueError):
    """A payload that is not a valid message: the text says what is wrong."""


def _vector(n: int) -> Callable[[Any], bool]:
    def check(value: Any) -> bool:
        return (isinstance(value, list) and len(value) == n
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                        for x in value))
    check.__doc__ = f"a list of {n} finite numbers"
    return check


def _of(*types: type) -> Callable[[Any], bool]:
    def check(value: Any) -> bool:
        return isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
    check.__doc__ = " or ".join("null" if t is type(None) else t.__name__ for t in types)
    return check


def _choice(choices: tuple[str, ...]) -> Callable[[Any], bool]:
    def check(value: Any) -> bool:
        return value in choices
    check.__doc__ = "one of " + ", ".join(choices)
    return check


def _objects(value: Any) -> bool:
    """a list of objects, each with a name, a position (3) and a quaternion (4)"""
    return isinstance(value, list) and all(
        isinstance(o, dict) and isinstance(o.get("name"), str) and _VEC3(o.get("position"))
        and _VEC4(o.get("quaternion")) for o in value)


_VEC3, _VEC4 = _vector(3), _vector(4)
_NUM = _of(int, float)
_STR = _of(str)
_OPT_STR = _of(str, type(None))
_DICT = _of(dict)
_LIST = _of(list)

# kind -> {field: (check, required)}
SCHEMA: dict[str, dict[str, tuple[Any, bool]]] = {
    # robot state, published by the driver at >= 100 Hz on <prefix>/state
    "state": {
        "time": (_NUM, True), "joints": (_vector(6), True), "position": (_vector(3), True),
        "orientation": (_vector(4), True), "gripper": (_NUM, True), "moving": (_of(bool), True),
        "error": (_OPT_STR, False), "error_code": (_of(int), False),
        "motions": (_DICT, False),  # motion id -> {status, progress, error, duration}
    },
    # objects seen by vision (perception.VisionService.snapshot()), on <prefix>/vision/objects
    "objects": {"time": (_NUM, True), "frame": (_STR, False), "objects": (_objects, True),
                "unknown_ids": (_LIST, False)},
    # a tree status snapshot, on <prefix>/bt/<tree>/status
    "status": {
        "tree": (_STR, True), "run": (_STR, False), "seq": (_of(int), True), "tick": (_of(int), True), "time": (_NUM, True),
        "root": (_choice(STATUSES), True), "nodes": (_LIST, True), "status": (_LIST, True),
        "feedback": (_DICT, True), "blackboard": (_DICT, True), "stats": (_DICT, True),
        "done": (_of(bool), False),
    },
    # a question for the human, on <prefix>/hri/request; deadline is wall time (time.time()) or null
    "hri.request": {"id": (_STR, True), "prompt": (_STR, True), "deadline": (_of(int, float, type(None)), True)},
    # the human's answer, on <prefix>/hri/response
    "hri.response": {"id": (_STR, True), "answer": (_choice(HRI_ANSWERS), True)},
    # a command to the driver: the payload of a query on <prefix>/driver/command; `lease` is the token
    # `acquire` returned (every command but `limits` and `acquire` needs the lease's)
    "command": {"client": (_STR, True), "op": (_STR, True), "args": (_DICT, True), "lease": (_OPT_STR, False)},
    # the driver's reply to a command
    "reply": {"ok": (_of(bool), True), "result": (lambda v: True, False), "error": (_OPT_STR, False),
              "error_type": (_OPT_STR, False), "code": (_of(int, type(None)), False)},
    # "I am still commanding you", from the lease holder's ticking thread on <prefix>/driver/heartbeat:
    # only one carrying the lease's token renews it
    "heartbeat": {"client": (_STR, True), "time": (_NUM, True), "lease": (_OPT_STR, False)},
}


def _default(value: Any) -> Any:
    """json.dumps fallback: numpy values, dataclasses, tuples/sets; anything else as its repr."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, (set, frozenset)):
        return sorted(value, key=repr)
    return repr(value)


def dumps(value: Any) -> str:
    """Compact JSON of any value (non-JSON values converted as `_default` says); NaN becomes null."""
    try:
        return json.dumps(value, separators=(",", ":"), default=_default, allow_nan=False)
    except ValueError:  # NaN or infinity somewhere: rare, so pay for the cleaning only then
        return json.dumps(_finite(json.loads(json.dumps(value, default=_default))), separators=(",", ":"))


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    return value


def message(kind: str, **fields: Any) -> dict[str, Any]:
    """A message dict of `kind` (checked against the schema: a bad one is a programming error)."""
    msg = {"v": VERSION, "kind": kind, **fields}
    validate(json.loads(dumps(msg)))
    return msg


def encode(msg: dict[str, Any]) -> bytes:
    """The wire form of a message dict."""
    return dumps(msg).encode()


def validate(msg: Any) -> dict[str, Any]:
    """Return `msg` if it is a valid message, else raise MessageError saying what is wrong."""
    if not isinstance(msg, dict):
        raise MessageError(f"expected a JSON object, got {type(msg).__name__}")
    version = msg.get("v")
    if version not in SUPPORTED_VERSIONS:
        raise MessageError(f"unsupported schema version {version!r} (supported: {sorted(SUPPORTED_VERSIONS)})")
    kind = msg.get("kind")
    fields = SCHEMA.get(kind) if isinstance(kind, str) else None
    if fields is None:
        raise MessageError(f"unknown message kind {kind!r}")
    for name, (check, required) in fields.items():
        if name not in msg:
            if required:
                raise MessageError(f"{kind} message: missing field '{name}'")
        elif not check(msg[name]):
            raise MessageError(f"{kind} message: field '{name}' must be {check.__doc__}, got {msg[name]!r:.80}")
    return msg


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number (numbers on the bus are finite)")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text:.40} is out of range (numbers on the bus are finite)")
    return value


def _bounded_int(text: str) -> int:
    value = int(text)
    if abs(value) > MAX_INT:
        raise ValueError(f"the integer {text:.40} is out of range (at most {MAX_INT:.3g} in magnitude)")
    return value


def decode(payload: bytes | str, kind: str | None = None) -> dict[str, Any]:
    """Parse and validate a payload; with `kind`, also require that kind. Raises MessageError."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageError(f"{len(payload)} bytes, more than the {MAX_PAYLOAD_BYTES // 2**20} MB a message may have")
    try:
        msg: dict[str, Any] = json.loads(payload, parse_constant=_no_constant, parse_float=_finite_float, parse_int=_bounded_int)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MessageError(f"not JSON: {exc}") from None
    except RecursionError:
        raise MessageError("nested too deep") from None
    validate(msg)
    if kind is not None and msg["kind"] != kind:
        raise MessageError(f"expected a {kind} message, got {msg['kind']}")
    return msg


_warn = ThrottledWarning(log)  # a broken publisher at 100 Hz must not flood the log


def read(payload: bytes | str, key: str, kind: str | None = None) -> dict[str, Any] | None:
    """`decode`, but a malformed message is logged as a warning (naming `key`) and gives None."""
    return read_explained(payload, key, kind)[0]


def read_explained(payload: bytes | str, key: str, kind: str | None = None) -> tuple[dict[str, Any] | None, str | None]:
    """`read`, and what is wrong with a malformed message (None for a valid one): a query's refusal."""
    try:
        return decode(payload, kind), None
    except MessageError as exc:
        _warn(key, f"ignored a malformed message on {key}: {exc}")
        return None, str(exc)


def state_message(state: Any, motions: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """A `state` message from a drivers.robot.RobotState (duck-typed; bt_runtime imports no drivers)."""
    msg = {"v": VERSION, "kind": "state", "time": float(state.time),
           "joints": np.asarray(state.joints, float).tolist(),
           "position": np.asarray(state.position, float).tolist(),
           "orientation": np.asarray(state.orientation, float).tolist(),
           "gripper": float(state.gripper), "moving": bool(state.moving),
           "error": state.error, "error_code": int(state.error_code)}
    if motions:
        msg["motions"] = motions
    return msg


def hri_request(request_id: str, prompt: str, deadline: float | None = None) -> dict[str, Any]:
    """A question for the human; `deadline` is wall time (time.time()) after which nobody waits."""
    return message("hri.request", id=request_id, prompt=prompt, deadline=deadline)


def hri_response(request_id: str, answer: str) -> dict[str, Any]:
    """The human's answer to request `request_id`: "confirm" or "refuse"."""
    return message("hri.response", id=request_id, answer=answer)
