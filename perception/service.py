"""The in-process vision service: camera + detector + glossary -> the latest objects in the base frame.

Publishing is a thin layer on top: `add_listener(fn)` calls `fn(snapshot)` after every processed frame,
with a JSON-serialisable snapshot (see `snapshot()`); the bus command forwards it to zenoh.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np

from bt_runtime.util.errors import UserError

from .camera import CameraSource, Frame
from .debug import draw_markers, encode_jpeg, save_image
from .glossary import Glossary, load_glossary
from .markers import Marker, MarkerNoise, detect_markers
from .objects import TrackedObject
from .tracks import ObjectTracker

log = logging.getLogger(__name__)


class VisionError(UserError):
    """An object that cannot be located: unknown name, never seen, stale, or its tag seen at two places."""


class ObjectQueries:
    """`objects`, `locate` and `visible` of a vision service: subclasses give `glossary`, `max_age`, `now()`,
    `_lock` and `_tracked()` (name -> TrackedObject, read under `_lock`), and may say in `_silence()` why
    nothing fresh may be known."""

    def _tracked(self) -> dict[str, TrackedObject]:
        raise NotImplementedError

    def _silence(self) -> str:
        """Appended to the errors of objects not seen or stale."""
        return ""

    def objects(self, max_age: float | None = None) -> list[TrackedObject]:
        """Every object seen so far, or only those seen within `max_age` seconds."""
        now = self.now()
        with self._lock:
            return [o for o in self._tracked().values() if max_age is None or o.age(now) <= max_age]

    def locate(self, name: str, max_age: float | None = None) -> TrackedObject:
        """The object called `name`, seen within `max_age` (default `self.max_age`) and not ambiguous;
        VisionError otherwise (GlossaryError for a name the glossary does not list)."""
        spec = self.glossary.get(name)
        max_age = self.max_age if max_age is None else max_age
        with self._lock:
            obj = self._tracked().get(name)
        if obj is None:
            raise VisionError(f"{name} (tag {spec.tag_id}) has not been seen{self._silence()}")
        if obj.ambiguous:
            places = "; ".join(np.array2string(c, precision=3) for c in obj.candidates)
            raise VisionError(f"{name}: tag {spec.tag_id} seen at {len(obj.candidates)} places ({places}): "
                              "not averaged, remove the duplicate")
        age = obj.age(self.now())
        if age > max_age:
            raise VisionError(f"{name} (tag {spec.tag_id}) last seen {age:.2f} s ago (limit {max_age:.2f} s)"
                              f"{self._silence()}")
        return obj

    def visible(self, name: str, max_age: float | None = None) -> bool:
        """Whether `locate(name, max_age)` would succeed (an unknown name is still an error)."""
        try:
            self.locate(name, max_age)
        except VisionError:
            return False
        return True


class VisionService(ObjectQueries):
    """Turns camera frames into tracked objects (perception/tracks.py: which of a tag's two poses, and which
    sightings, to believe).

    Drive it in lock-step with a simulation (`step()` per tick) or from a thread (`start(period)`).
    Pose solutions whose depth disagrees with them by more than `depth_tolerance` (m) are left out, and
    markers without one are dropped.
    `max_age` (s, on the camera's clock) is the default staleness limit of `locate` and `visible`.
    `noise` (a MarkerNoise) perturbs the detections, for randomised simulations.
    """

    def __init__(self, camera: CameraSource, glossary: Glossary | None = None, *, window: float = 0.5,
                 max_age: float = 1.0, depth_tolerance: float = 0.02, now: Callable[[], float] | None = None,
                 noise: MarkerNoise | None = None):
        self.camera, self.noise = camera, noise
        self.glossary = glossary if glossary is not None else load_glossary()
        self.tracker = ObjectTracker(self.glossary, window=window)
        self.max_age, self.depth_tolerance = max_age, depth_tolerance
        self.now = now or camera.now
        self._names = {o.tag_id: o.name for o in self.glossary}
        self._listeners: list[Callable[[dict], None]] = []
        self._last: tuple[Frame, list[Marker]] | None = None
        self._unknown_ids: dict[int, float] = {}  # tag id -> last time seen
        self._requests: list[tuple[float, Callable[[Frame], Any], Future]] = []   # see measure()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: Exception | None = None

    # --- input -------------------------------------------------------------------------------------
    def add_listener(self, fn: Callable[[dict], None]) -> None:
        """Call `fn(snapshot)` after each processed frame (from the thread that processed it)."""
        self._listeners = [*self._listeners, fn]

    def remove_listener(self, fn: Callable[[dict], None]) -> None:
        """Stop calling `fn` (added by `add_listener`)."""
        self._listeners = [f for f in self._listeners if f != fn]

    def step(self) -> list[Marker]:
        """Read one frame from the camera and process it."""
        return self.process(self.camera.read())

    def process(self, frame: Frame) -> list[Marker]:
        """Detect, locate in the base frame, update the tracked objects, notify listeners; the markers."""
        if frame.T_base_cam is None:
            raise VisionError(f"camera '{frame.camera}' gave a frame without its pose (T_base_cam): "
                              "objects cannot be placed in the base frame")
        markers = detect_markers(frame.rgb, frame.K, frame.dist, self.glossary.marker_sizes(),
                                 self.glossary.dictionary, depth=frame.depth, noise=self.noise)
        seen, unknown = [], []
        for m in markers:
            if m.T_cam_tag is None:  # no size: an id the glossary does not list
                unknown.append(m.id)
                continue
            solutions = [s for s in m.plausible() if s.depth_residual is None or s.depth_residual <= self.depth_tolerance]
            if not solutions:
                log.debug("tag %d dropped: depth disagrees with its pose by %.3f m", m.id, m.depth_residual)
                continue
            seen.append((m, solutions))
        with self._lock:
            for tag_id in unknown:
                if tag_id not in self._unknown_ids:
                    log.warning("tag id %d is not in the glossary %s", tag_id, self.glossary.source)
                self._unknown_ids[tag_id] = frame.timestamp
            self.tracker.update(seen, frame.T_base_cam, frame.timestamp, frame.camera)
            self._last = (frame, markers)
            due = [r for r in self._requests if frame.timestamp >= r[0]]
            self._requests = [r for r in self._requests if frame.timestamp < r[0]]
        for _, fn, request in due:
            fulfil(request, fn, frame)
        if self._listeners:
            snap = self.snapshot()
            for fn in self._listeners:
                fn(snap)
        return markers

    # --- queries -----------------------------------------------------------------------------------
    def _tracked(self) -> dict[str, TrackedObject]:
        return self.tracker.objects

    def locate(self, name: str, max_age: float | None = None) -> TrackedObject:
        self._raise_thread_error()
        return super().locate(name, max_age)

    @property
    def unknown_ids(self) -> list[int]:
        """Tag ids seen that the glossary does not list."""
        with self._lock:
            return sorted(self._unknown_ids)

    def snapshot(self) -> dict:
        """JSON-serialisable state: time, objects (TrackedObject.to_dict, with age) and unknown tag ids."""
        now = self.now()
        with self._lock:
            objects = [dict(o.to_dict(), age=o.age(now)) for o in self.tracker.objects.values()]
            unknown = sorted(self._unknown_ids)
        return {"time": now, "objects": objects, "unknown_ids": unknown}

    def measure(self, fn: Callable[[Frame], Any], after: float) -> Future:
        """`fn(frame)` of the first frame taken at or after `after` (camera clock) and processed from now on,
        as a Future (its exception if `fn` raises). It runs on the thread that processes that frame, so a
        slow measurement (a depth image's, say) holds no tick; cancel the Future to drop the request.
        VisionError at once if the vision thread has stopped (no frame would come)."""
        self._raise_thread_error()
        request: Future = Future()
        with self._lock:
            self._requests.append((after, fn, request))
        return request

    # --- debug images --------------------------------------------------------------------------------
    def debug_image(self) -> np.ndarray | None:
        """The latest frame with its detections drawn (None before the first frame)."""
        with self._lock:
            last = self._last
        if last is None:
            return None
        frame, markers = last
        return draw_markers(frame.rgb, markers, frame.K, frame.dist, self._names)

    def debug_jpeg(self, quality: int = 80) -> bytes | None:
        """`debug_image()` as JPEG bytes (for recordings), None before the first frame."""
        image = self.debug_image()
        return None if image is None else encode_jpeg(image, quality)

    def save_debug(self, path: str | Path) -> Path:
        image = self.debug_image()
        if image is None:
            raise VisionError("no frame processed yet: nothing to draw")
        return save_image(path, image)

    # --- running on its own --------------------------------------------------------------------------
    def start(self, period: float = 1 / 30) -> None:
        """Process frames in a background thread every `period` seconds until `stop()`."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=(period,), name="vision", daemon=True)
        self._thread.start()

    def _run(self, period: float) -> None:
        while not self._stop.is_set():
            try:
                self.step()
            except Exception as exc:  # kept and re-raised by locate(): a dead camera must not go unnoticed
                self.error = exc
                log.error("vision stopped: %s", exc)
                return
            self._stop.wait(period)

    def _raise_thread_error(self) -> None:
        if self.error is not None:
            raise VisionError(f"vision stopped: {self.error}")

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def close(self) -> None:
        self.stop()
        self.camera.close()


def fulfil(request: Future, fn: Callable[[Frame], Any], frame: Frame) -> None:
    """Set `request`'s result to `fn(frame)`, or its exception; nothing if it was cancelled."""
    if not request.set_running_or_notify_cancel():
        return
    try:
        request.set_result(fn(frame))
    except Exception as exc:  # handed to whoever waits on the request, on their thread
        request.set_exception(exc)
