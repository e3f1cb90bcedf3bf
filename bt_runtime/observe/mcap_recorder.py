"""`bt-runtime run ... --record run.mcap`: the run as an MCAP file that Foxglove (and `bt-runtime replay`) opens.

Topics, every message JSON with a JSON Schema:
  /bt/events      the flight recorder's records (start, status, feedback, bb, end; see recorder.py), one a
                  message: `bt-runtime replay run.mcap` reads these as it reads a JSONL log
  /robot/joints   `{time, name, position}`: the six joint angles (rad), sampled after the ticks at least
                  STATE_PERIOD of run time apart (25 Hz at the runner's 50 Hz), and at the end
  /robot/gripper  `{time, position}`: 0 closed .. 850 open
  /tf             `foxglove.FrameTransform` base -> tcp, so that Foxglove's 3-D panel draws the TCP, and
                  base -> each object the vision service located
  /camera/wrist   `foxglove.CompressedImage` (JPEG) of every frame the vision service processed, with the
                  detected markers drawn on it
  /vision/objects `{time, objects, unknown_ids}`: the vision service's snapshot after each frame
  /hri            each request to the person when it opens and when it closes (confirmed, refused,
                  expired, withdrawn), with who answered and why
  /trajectory/planned   `foxglove.PosesInFrame`: each motion the robot accepted, as its trajectory
                  listeners hear of it (drivers/robot.py): the trajectory handed to `execute` (a skill's,
                  MoveTo's plan), a pose every PATH_PERIOD of its time and its last; a `move_to` the
                  driver plans itself (the xArm's) as its start and target
  /trajectory/executed  `foxglove.PosesInFrame`: the TCP poses sampled while that motion ran, published
                  when it ends (done, stopped, failed) or when the recording closes
Camera and objects come from a vision service of this process that offers `add_listener` and
`debug_jpeg` (perception's VisionService); with vision on the bus (a `services["bus"]` and a vision
service without listeners: `serve vision`, `serve driver --robot sim --vision`, `xarm-emulator --vision`) the
objects messages are recorded from the bus instead (there are no frames in this process then).
The calling threads (the tick thread; vision's, the bus's and the driver's server's) only append a message's
parts to a list; a thread of the recorder's own takes the list every WRITE_PERIOD, encodes the messages
(JSON, base64) and writes them, so that a tick neither encodes, nor waits for the disk, nor wakes a thread
per message. The camera's JPEG is encoded in the thread that processed the frame (the image with its
markers drawn is that frame's).
The file survives a crash (SIGKILL, the OOM killer, a power cut): the header is on disk when the recorder
starts, and the writer thread closes a chunk, writes and syncs it every CHUNK_PERIOD, so a run killed
loses about its last second; `read_events` reads such a file to where it ends. A write that fails (a full
disk) stops the run at the next tick, as a flight log's does, and is reported once, naming the file.
Log times are the run clock's time after the wall-clock time the run started (ns), so that every topic
lines up on one timeline; a recording without a tree (`serve driver --record`, `sample_every`) stamps
the wall clock. The robot is read by duck typing (`state()`, `add_trajectory_listener`): the core imports
no drivers. `close` removes every listener the recorder added (robot, person, vision, bus).
"""

from __future__ import annotations

import base64
import functools
import json
import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from py_trees.common import Status

from ..util.errors import UserError
from ..util.fileio import check_writable, create_stream, open_regular
from ..util.jsonsafe import to_jsonable
from ..util.logthrottle import ThrottledWarning
from .recorder import FlightRecorder

if TYPE_CHECKING:
    from ..bus.session import Bus
    from ..core.context import Context
    from ..hri.channel import Request
    from ..tree.loader import LoadedTree

_Encode = Callable[..., bytes]  # (log_ns, *args) -> a message's bytes

FRAME_TRANSFORM_SCHEMA: dict[str, Any] = {  # Foxglove's foxglove.FrameTransform, JSON encoding
    "title": "foxglove.FrameTransform", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
        "translation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}},
        "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}},
    },
}
_VECTOR = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUATERNION = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
POSES_IN_FRAME_SCHEMA: dict[str, Any] = {  # Foxglove's foxglove.PosesInFrame, JSON encoding
    "title": "foxglove.PosesInFrame", "type": "object",
    "properties": {
        "timestamp": FRAME_TRANSFORM_SCHEMA["properties"]["timestamp"], "frame_id": {"type": "string"},
        "poses": {"type": "array", "items": {"type": "object", "properties": {
            "position": _VECTOR, "orientation": _QUATERNION}}},
    },
}
TOPICS = {  # topic -> (schema name, JSON Schema)
    "/bt/events": ("bt_runtime.FlightRecord", {"type": "object", "properties": {"ev": {"type": "string"}}}),
    "/robot/joints": ("bt_runtime.JointState", {"type": "object", "properties": {
        "time": {"type": "number"}, "name": {"type": "array", "items": {"type": "string"}},
        "position": {"type": "array", "items": {"type": "number"}}}}),
    "/robot/gripper": ("bt_runtime.Gripper", {"type": "object", "properties": {
        "time": {"type": "number"}, "position": {"type": "number"}}}),
    "/tf": ("foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA),
    "/camera/wrist": ("foxglove.CompressedImage", {  # Foxglove's, JSON encoding: data is base64
        "title": "foxglove.CompressedImage", "type": "object", "properties": {
            "timestamp": FRAME_TRANSFORM_SCHEMA["properties"]["timestamp"], "frame_id": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"}, "format": {"type": "string"}}}),
    "/hri": ("bt_runtime.HriRequest", {"type": "object", "properties": {
        "id": {"type": "string"}, "prompt": {"type": "string"}, "state": {"type": "string"},
        "action": {"type": ["string", "null"]}, "by": {"type": "string"}, "reason": {"type": "string"}}}),
    "/vision/objects": ("bt_runtime.VisionObjects", {"type": "object", "properties": {
        "time": {"type": "number"}, "objects": {"type": "array"}, "unknown_ids": {"type": "array"}}}),
    "/trajectory/planned": ("foxglove.PosesInFrame", POSES_IN_FRAME_SCHEMA),
    "/trajectory/executed": ("foxglove.PosesInFrame", POSES_IN_FRAME_SCHEMA),
}
log = logging.getLogger("bt_runtime.observe.mcap_recorder")
JOINTS = [f"joint{i}" for i in range(1, 7)]
WRITE_PERIOD = 0.1  # s between the writer thread's turns
CHUNK_PERIOD = 1.0  # s between the chunks written and synced: what a crash may lose
STATE_PERIOD = 0.04  # s of run time between the robot's samples in a run (reading the state is most of the cost)
PATH_PERIOD = 0.02  # s of a planned trajectory's time between the poses recorded of it (50 Hz)


def _writer_module() -> ModuleType:
    try:
        from mcap import writer
    except ImportError:
        raise UserError("--record needs the mcap package: pip install 'bt-runtime[record]'") from None
    return writer


def check_record_path(path: str) -> None:
    """Fail before a backend starts when `--record PATH` cannot be an MCAP file written here."""
    if Path(path).suffix != ".mcap":
        raise UserError(f"--record {path}: the recording is an MCAP file; name it *.mcap")
    _writer_module()
    if not Path(path).resolve().parent.is_dir():
        raise UserError(f"--record {path}: no such folder")
    try:
        check_writable(path)
    except OSError as exc:
        raise UserError(f"--record {path}: cannot write: {exc.strerror or exc}") from None


class _Lines:
    """The text stream FlightRecorder writes to: each line becomes one /bt/events message."""

    def __init__(self, recorder: McapRecorder):
        self.recorder = recorder

    def write(self, text: str) -> None:
        for line in text.splitlines():
            self.recorder.put_raw("/bt/events", line.encode())

    def flush(self) -> None:
        pass


class McapRecorder:
    """A runner observer writing the run (tree, blackboard, robot state) to an MCAP file at `path`.

    Without a tree (`serve driver --record`): `watch_robot`, `sample_every`, then `close`."""

    def __init__(self, path: str | Path):
        writer = _writer_module()
        try:
            self._file = create_stream(path)   # closed in close
            self._writer = writer.Writer(self._file)
            self._writer.start(library="bt-runtime")
            self._file.flush()                 # the magic and the header, on disk at once
        except OSError as exc:
            raise UserError(f"--record {path}: cannot write: {exc.strerror or exc}") from None
        self._channels = {}
        for topic, (name, schema) in TOPICS.items():
            schema_id = self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(topic, "json", schema_id)
        self._events = FlightRecorder(_Lines(self))
        self._t0_ns = time.time_ns()
        self._log_ns: int | None = None   # the run clock's time of the tick; None: the wall clock
        self._sampled_at = -float("inf")  # the run clock's time of the last robot sample
        self._robot = None
        self._motions = _Motions(self)
        self._undo: list[Callable[[], object]] = []             # what close() takes back: listeners, subscriptions
        self._sampler: threading.Thread | None = None
        self._closing = threading.Event()
        self._path = path
        self._error: BaseException | None = None   # the writer thread's, raised once by _report
        self._reported = self._closed = False
        # the calling threads only append (channel, log time, encoder, its arguments): encoding, chunking,
        # compression and the disk happen in the writer thread
        self._pending: list[tuple[int, int, _Encode, tuple[Any, ...]]] = []
        self._pending_lock = threading.Lock()
        self._written = threading.Event()   # set: the writer's last turn
        self._thread = threading.Thread(target=self._write, name="mcap-writer", daemon=True)
        self._thread.start()

    def _now_ns(self) -> int:
        return time.time_ns() if self._log_ns is None else self._log_ns

    def defer(self, topic: str, encode: _Encode, *args: Any) -> None:
        """A message on `topic` stamped now, whose bytes the writer thread makes: `encode(log_ns, *args)`."""
        item = (self._channels[topic], self._now_ns(), encode, args)
        with self._pending_lock:
            self._pending.append(item)

    def put_raw(self, topic: str, data: bytes) -> None:
        """A message of encoded bytes on `topic`, stamped now."""
        self.defer(topic, _as_is, data)

    def put(self, topic: str, message: dict[str, Any]) -> None:
        """A JSON-serialisable message on `topic`, stamped now (encoded in the writer thread: pass what
        does not change afterwards)."""
        self.defer(topic, _json, message)

    def _write(self) -> None:
        last = False
        synced = time.monotonic()
        while not last:
            last = self._written.wait(WRITE_PERIOD)
            with self._pending_lock:
                batch, self._pending = self._pending, []
            if self._error is not None:
                continue   # after an error: dropped
            try:
                for item in batch:
                    self._write_message(*item)
                if not last and time.monotonic() - synced >= CHUNK_PERIOD:
                    synced = time.monotonic()
                    self._writer.flush()   # the chunk so far, with its index, out of memory ...
                    os.fsync(self._file.fileno())   # ... and on the disk
            except BaseException as exc:  # noqa: BLE001 - a full disk, say: reported by the next tick or close()
                self._error = exc

    def _report(self) -> None:
        """A UserError for the writer's error, the first time it is seen."""
        if self._error is not None and not self._reported:
            self._reported = True
            reason = getattr(self._error, "strerror", None) or self._error
            raise UserError(f"--record {self._path}: writing the recording failed: {reason}")

    def _write_message(self, channel: int, log_ns: int, encode: _Encode, args: tuple[Any, ...]) -> None:
        self._writer.add_message(channel, log_ns, encode(log_ns, *args), log_ns)

    # -- the runner's observer ------------------------------------------------------------------------
    def start(self, tree: LoadedTree, context: Context) -> None:
        services = getattr(context, "services", {})
        self._at(context.clock.now())
        robot = services.get("robot")
        if callable(getattr(robot, "state", None)):
            self.watch_robot(robot)
        hri = services.get("hri")
        if callable(getattr(hri, "add_listener", None)):
            self._listen(hri, self._record_hri)
        vision = services.get("vision")
        if callable(getattr(vision, "add_listener", None)) and callable(getattr(vision, "debug_jpeg", None)):
            self._listen(vision, functools.partial(self._record_vision, vision))
        elif vision is not None and "bus" in services:
            self.watch_bus_vision(services["bus"])
        self._events.start(tree, context)
        self._sampled_at = context.clock.now()
        self.record_robot()

    def tick(self, tree: LoadedTree, tick_count: int, now: float) -> None:
        self._report()   # a recording that fails stops the run, as a flight log does
        self._at(now)
        self._events.tick(tree, tick_count, now)
        if now - self._sampled_at >= STATE_PERIOD - 1e-9:
            self._sampled_at = now
            self.record_robot()

    def tree_changed(self, tree: LoadedTree) -> None:
        """A subtree reloaded: the new node table on /bt/events, as the flight log writes it."""
        self._events.tree_changed(tree)

    def stop(self, tree: LoadedTree, status: Status) -> None:
        self._events.stop(tree, status)
        self.record_robot()   # where the robot ended
        self.close()

    def _at(self, now: float) -> None:
        self._log_ns = self._t0_ns + int(now * 1e9)

    # -- sources --------------------------------------------------------------------------------------
    def _listen(self, source: Any, fn: Callable[..., object]) -> None:
        """`source.add_listener(fn)`, removed again by `close` (when the source offers `remove_listener`)."""
        source.add_listener(fn)
        remove = getattr(source, "remove_listener", None)
        if callable(remove):
            self._undo.append(lambda: remove(fn))

    def watch_robot(self, robot: Any) -> None:  # a drivers.robot.Robot (the core imports no plugin)
        """Record `robot`'s state at each `record_robot()` and, when it takes trajectory listeners (every
        drivers.robot.Robot does), each motion it accepts (planned) with the TCP poses sampled while it
        runs (executed)."""
        self._robot = robot
        if callable(getattr(robot, "add_trajectory_listener", None)):
            robot.add_trajectory_listener(self._motions.accepted)
            self._undo.append(lambda: robot.remove_trajectory_listener(self._motions.accepted))

    def watch_bus_vision(self, bus: Bus) -> None:
        """Record the objects messages of a vision process on `bus` (its `keys.vision_objects`)."""
        subscription = bus.subscribe(bus.keys.vision_objects, self._record_objects, kind="objects")
        self._undo.append(subscription.undeclare)

    def sample_every(self, period: float) -> None:
        """Record the watched robot every `period` seconds of wall time from a thread, until `close`."""
        warn = ThrottledWarning(log, 5.0)

        def sample() -> None:
            while not self._closing.wait(period):
                try:
                    self.record_robot()
                except Exception as exc:  # noqa: BLE001 - a robot that cannot be read now: the next sample tries
                    warn("sample", f"recording {self._path}: the robot state could not be read: {exc}")
        self._sampler = threading.Thread(target=sample, name="mcap-sampler", daemon=True)
        self._sampler.start()

    def close(self) -> None:
        """End the recording: sources released, running motions' executed paths published, file finished
        (a UserError when writing failed and no tick has said so yet)."""
        if self._closed:
            return
        self._closed = True
        self._closing.set()
        if self._sampler is not None:
            self._sampler.join()
        for undo in reversed(self._undo):
            undo()
        self._undo.clear()
        self._motions.finish_all()
        self._written.set()
        self._thread.join()
        if self._error is None:
            try:
                self._writer.finish()
            except OSError as exc:
                self._error = exc
        try:
            self._file.close()   # closes the file also when its last flush fails
        except OSError as exc:
            self._error = self._error or exc
        self._report()

    # -- messages -------------------------------------------------------------------------------------
    def put_poses(self, topic: str, positions: ArrayLike, orientations: ArrayLike,
                  t: Sequence[float] | np.ndarray | None = None) -> None:
        """A path of TCP poses in the base frame as a foxglove.PosesInFrame on `topic`; with its times `t`,
        a pose every PATH_PERIOD of them (and the last)."""
        self.defer(topic, _poses, positions, orientations, t)

    def _record_hri(self, request: Request) -> None:
        self.put("/hri", to_jsonable(request))

    def _record_vision(self, vision: Any, snapshot: dict[str, Any]) -> None:  # a perception service
        """After each processed frame (in the thread that processed it): the image and the objects."""
        jpeg = vision.debug_jpeg()
        if jpeg is not None:
            self.defer("/camera/wrist", _image, jpeg)
        self._record_objects(snapshot)

    def _record_objects(self, snapshot: dict[str, Any]) -> None:
        self.put("/vision/objects", {"time": snapshot["time"], "objects": to_jsonable(snapshot["objects"]),
                                     "unknown_ids": to_jsonable(snapshot.get("unknown_ids", []))})
        for obj in snapshot["objects"]:
            if "position" in obj and "quaternion" in obj:   # a publisher may send positions alone
                self.defer("/tf", _transform, obj["name"], obj["position"], obj["quaternion"])

    def record_robot(self) -> None:
        """The watched robot's state now (joints, gripper, the TCP transform); nothing without a robot."""
        if self._robot is None:
            return
        state = self._robot.state()   # a snapshot: its arrays are not changed afterwards
        self.defer("/robot/joints", _joints, state.time, state.joints)
        self.defer("/robot/gripper", _gripper, state.time, state.gripper)
        self.defer("/tf", _transform, "tcp", state.position, state.orientation)
        self._motions.sampled(state)


# -- encoders: `encode(log_ns, *args) -> bytes`, run in the writer thread --------------------------------
# The state's three topics (3 of every 4 messages) and the paths' poses are formatted from templates, their
# lengths (m), angles (rad) and quaternions to six decimals (1 um, 1 urad: below what the arm resolves):
# a quarter of the time of the JSON encoder's shortest-repr floats, and shorter (bench/record.py per topic).
_dumps = json.JSONEncoder(separators=(",", ":")).encode
_F = "%.6f"
_JOINTS = '{"time":%r,"name":' + _dumps(JOINTS) + ',"position":[' + ",".join([_F] * 6) + "]}"
_GRIPPER = '{"time":%r,"position":%r}'
_STAMP = '"timestamp":{"sec":%d,"nsec":%d}'
_XYZ, _XYZW = '{"x":%s,"y":%s,"z":%s}' % ((_F,) * 3), '{"x":%s,"y":%s,"z":%s,"w":%s}' % ((_F,) * 4)
_TRANSFORM = ("{" + _STAMP + ',"parent_frame_id":"base","child_frame_id":%s,"translation":' + _XYZ
              + ',"rotation":' + _XYZW + "}")
_POSE = '{"position":' + _XYZ + ',"orientation":' + _XYZW + "}"
_POSES = '{' + _STAMP + ',"frame_id":"base","poses":[%s]}'


def _as_is(_log_ns: int, data: bytes) -> bytes:
    return data


def _json(_log_ns: int, message: dict[str, Any]) -> bytes:
    return _dumps(message).encode()


def _stamp(log_ns: int) -> dict[str, int]:
    sec, nsec = divmod(log_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _joints(_log_ns: int, t: float, joints: ArrayLike) -> bytes:
    return (_JOINTS % (float(t), *np.asarray(joints, float).tolist())).encode()


def _gripper(_log_ns: int, t: float, position: float) -> bytes:
    return (_GRIPPER % (float(t), float(position))).encode()


def _transform(log_ns: int, child: str, position: ArrayLike, quaternion: ArrayLike) -> bytes:
    return (_TRANSFORM % (*divmod(log_ns, 1_000_000_000), _dumps(child), *np.asarray(position, float).tolist(),
                          *np.asarray(quaternion, float).tolist())).encode()


def _poses(log_ns: int, positions: ArrayLike, orientations: ArrayLike, t: Sequence[float] | np.ndarray | None) -> bytes:
    poses = np.hstack([np.asarray(positions, float).reshape(-1, 3), np.asarray(orientations, float).reshape(-1, 4)])
    if t is not None and len(t) > 2:
        slot = np.floor(np.asarray(t, float) / PATH_PERIOD + 1e-6)   # 1e-6: 0.06 / 0.02 is 2.9999...
        keep = np.flatnonzero(np.diff(slot, prepend=-np.inf) > 0)   # the first pose in each period
        poses = poses[keep if keep[-1] == len(slot) - 1 else np.append(keep, len(slot) - 1)]
    body = ",".join([_POSE % tuple(pose) for pose in poses.tolist()])
    return (_POSES % (*divmod(log_ns, 1_000_000_000), body)).encode()


def _image(log_ns: int, jpeg: bytes) -> bytes:
    return _dumps({"timestamp": _stamp(log_ns), "frame_id": "wrist_cam", "format": "jpeg",
                   "data": base64.b64encode(jpeg).decode()}).encode()


class _Motions:
    """The motions the watched robot accepted: each one's planned path, and its executed one collected
    from the state samples while it runs. A motion may come from another thread (the driver's server)."""

    def __init__(self, recorder: McapRecorder):
        self.recorder = recorder
        self._running: list[tuple[Any, list[Any], list[Any]]] = []   # (motion, positions, orientations)
        self._lock = threading.Lock()

    def accepted(self, planned: Any) -> None:
        """The robot's trajectory listener: `planned` (a drivers.robot.PlannedMotion) was started."""
        self.recorder.put_poses("/trajectory/planned", planned.position, planned.orientation, planned.t)
        with self._lock:
            self._running.append((planned.motion, [planned.start.position], [planned.start.orientation]))

    def sampled(self, state: Any) -> None:  # a drivers.robot state sample
        with self._lock:
            running = self._running
            for _, positions, orientations in running:
                positions.append(state.position)
                orientations.append(state.orientation)
            self._running = [entry for entry in running if getattr(entry[0], "running", False)]
            ended = [entry for entry in running if not getattr(entry[0], "running", False)]
        for _, positions, orientations in ended:
            self.recorder.put_poses("/trajectory/executed", positions, orientations)

    def finish_all(self) -> None:
        with self._lock:
            running, self._running = self._running, []
        for _, positions, orientations in running:
            self.recorder.put_poses("/trajectory/executed", positions, orientations)


def read_events(path: str | Path, limit: int) -> tuple[list[str], str | None]:
    """The /bt/events records of a recording (at most `limit` bytes of them), as the lines of a JSONL flight
    log, and for a recording that ends before its footer (a run killed) a warning saying so. The file is
    read as a stream, so that one without its summary is read to where it ends."""
    try:
        from mcap.reader import NonSeekingReader
    except ImportError:
        raise UserError(f"{path}: reading MCAP needs the mcap package: pip install 'bt-runtime[record]'") from None
    lines: list[str] = []
    total = 0
    with open_regular(path) as stream:
        size = os.fstat(stream.fileno()).st_size
        reader = NonSeekingReader(stream, record_size_limit=size)   # no record is longer than the file
        try:
            for _, _, message in reader.iter_messages(topics=["/bt/events"], log_time_order=False):
                total += len(message.data)
                if total > limit:
                    raise UserError(f"{path}: its flight-recorder records take more than {limit >> 20} MB")
                lines.append(message.data.decode())
        except UserError:
            raise
        except Exception as exc:  # noqa: BLE001 - the parser of a hostile file raises struct, zstd, mcap errors
            if stream.tell() < size:
                raise UserError(f"{path}: not a readable MCAP recording: {str(exc) or type(exc).__name__} "
                                f"(at byte {stream.tell()} of {size})") from None
            return lines, (f"{path}: the recording ends in the middle, without its footer (the run was cut "
                           f"off): read to byte {size}")
    return lines, None
