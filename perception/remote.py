"""Vision over the bus: `RemoteVision` answers the vision nodes' queries from the objects messages of a
vision process (`bt-runtime serve vision`, or `serve driver --robot sim --vision`).

`provide` (entry point `vision_remote` of the group bt_runtime.services) gives a backend with a bus and no
camera of its own (`run --robot remote`, or `run --robot xarm --publish` with vision elsewhere) this service.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from bt_runtime.core.backend import service_provider
from bt_runtime.util.logthrottle import ThrottledWarning

from .glossary import Glossary, load_glossary
from .objects import TrackedObject
from .service import ObjectQueries

log = logging.getLogger("perception.remote")

WARN_EVERY = 5.0  # s between warnings about malformed objects messages


def tracked_object(record: dict, age: float, now: float) -> TrackedObject:
    """A TrackedObject from its `to_dict()` form, seen `age` seconds before `now` (the local clock).
    KeyError, TypeError or ValueError when a field is missing or mistyped."""
    position = np.asarray(record["position"], dtype=float).reshape(3)
    grasp = np.asarray(record["grasp_position"], dtype=float).reshape(3)
    candidates = [np.asarray(c, dtype=float).reshape(3) for c in record.get("candidates", [])]
    if not np.isfinite(float(record["yaw"])):
        raise ValueError(f"yaw of {record['name']} is not finite")
    return TrackedObject(name=record["name"], tag_id=int(record["tag_id"]), position=position,
                         yaw=float(record["yaw"]), timestamp=now - age, confidence=float(record["confidence"]),
                         grasp_position=grasp, observations=int(record.get("observations", 1)),
                         ambiguous=bool(record.get("ambiguous", False)), candidates=candidates,
                         camera=str(record.get("camera", "")), tilt=float(record.get("tilt", 0.0)))


class RemoteVision(ObjectQueries):
    """The query side of a VisionService (`objects`, `locate`, `visible`, `glossary`, `unknown_ids`), fed
    by the objects messages on `<prefix>/vision/objects`.

    Each message replaces what is known. Ages are the publisher's (its snapshot time minus the sighting's
    timestamp) plus the time since the message arrived, so they grow when the publisher falls silent and
    no clocks need to agree; the records' timestamps are on this object's clock (`now`, monotonic).
    """

    def __init__(self, bus: Any, glossary: Glossary | None = None, *, max_age: float = 1.0,
                 clock: Callable[[], float] = time.monotonic):
        self.bus, self.max_age, self.now = bus, max_age, clock
        self.glossary = glossary if glossary is not None else load_glossary()
        self._objects: dict[str, TrackedObject] = {}
        self._unknown_ids: list[int] = []
        self._received: float | None = None
        self._lock = threading.Lock()
        self._warn = ThrottledWarning(log, WARN_EVERY)  # a broken publisher at 10 Hz must not flood the log
        self._subscription = bus.subscribe(bus.keys.vision_objects, self._on_objects, kind="objects")

    def _on_objects(self, msg: dict) -> None:
        now = self.now()
        try:
            objects = {}
            for record in msg["objects"]:
                obj = tracked_object(record, max(0.0, float(msg["time"]) - float(record["timestamp"])), now)
                objects[obj.name] = obj
            unknown = sorted(int(i) for i in msg.get("unknown_ids", []))
        except (KeyError, TypeError, ValueError) as exc:
            problem = f"an object has no field {exc}" if isinstance(exc, KeyError) else f"{exc}"
            key = self.bus.keys.vision_objects
            self._warn(key, f"ignored a malformed objects message on {key}: {problem:.200}")
            return
        with self._lock:
            self._objects, self._unknown_ids, self._received = objects, unknown, now

    def _silence(self) -> str:
        """Why nothing fresh may be known, for error messages."""
        with self._lock:
            received = self._received
        if received is None:
            return (f": no objects message on {self.bus.keys.vision_objects} yet (is `bt-runtime serve vision` "
                    "or `serve driver --robot sim --vision` running?)")
        silent = self.now() - received
        return f" (vision silent for {silent:.2f} s)" if silent > 0.5 else ""

    def _tracked(self) -> dict[str, TrackedObject]:
        return self._objects

    @property
    def unknown_ids(self) -> list[int]:
        """Tag ids the publisher saw that its glossary does not list."""
        with self._lock:
            return list(self._unknown_ids)

    def close(self) -> None:
        self._subscription.undeclare()


@service_provider(provides=("vision", "glossary"), requires=("bus", "sim", "vision", "glossary"))
def provide(backend: Any, options: dict[str, Any]) -> None:
    """services["vision"] = RemoteVision on the backend's bus, when it has a bus, no simulated cell (whose
    wrist camera perception.provider serves) and no vision service yet; "glossary" too when missing."""
    services = backend.services
    if "bus" not in services or "sim" in services or "vision" in services:
        return
    if "glossary" not in services:
        services["glossary"] = load_glossary(options.get("glossary") or os.environ.get("BT_RUNTIME_GLOSSARY"))
    services["vision"] = RemoteVision(services["bus"], services["glossary"])
