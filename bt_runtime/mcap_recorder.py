"""`bt-runtime run ... --record run.mcap`: the run as an MCAP file that Foxglove (and `bt-runtime replay`) opens.

Topics, every message JSON with a JSON Schema:
  /bt/events      the flight recorder's records (start, status, feedback, bb, end; see recorder.py), one a
                  message: `bt-runtime replay run.mcap` reads these as it reads a JSONL log
  /robot/joints   `{time, name, position}`: the six joint angles (rad), sampled every tick
  /robot/gripper  `{time, position}`: 0 closed .. 850 open
  /tf             `foxglove.FrameTransform` base -> tcp, so that Foxglove's 3-D panel draws the TCP, and
                  base -> each object the vision service located
  /camera/wrist   `foxglove.CompressedImage` (JPEG) of every frame the vision service processed, with the
                  detected markers drawn on it
  /vision/objects `{time, objects, unknown_ids}`: the vision service's snapshot after each frame
  /hri            each request to the person when it opens and when it closes (confirmed, refused,
                  expired, withdrawn), with who answered and why
Camera and objects come from a vision service of this process that offers `add_listener` and
`debug_jpeg` (perception's VisionService); with vision on the bus they are not recorded here.
Messages are queued on the tick thread and written by a thread of the recorder's own.
Log times are the run clock's time after the wall-clock time the run started (ns), so that every topic
lines up on one timeline. The robot is read by duck typing (`context.services["robot"].state()`): the
core imports no drivers.
"""

from __future__ import annotations

import base64
import json
import queue
import threading
import time
from pathlib import Path
from typing import Any

from .errors import UserError
from .jsonsafe import to_jsonable
from .recorder import FlightRecorder

FRAME_TRANSFORM_SCHEMA = {  # Foxglove's foxglove.FrameTransform, JSON encoding
    "title": "foxglove.FrameTransform", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
        "translation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}},
        "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}},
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
}
JOINTS = [f"joint{i}" for i in range(1, 7)]


def _writer_module():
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
    """A runner observer writing the run (tree, blackboard, robot state) to an MCAP file at `path`."""

    def __init__(self, path: str | Path):
        writer = _writer_module()
        try:
            self._file = open(path, "wb")  # noqa: SIM115 (closed in stop)
        except OSError as exc:
            raise UserError(f"--record {path}: cannot write: {exc.strerror or exc}") from None
        self._writer = writer.Writer(self._file)
        self._writer.start(library="bt-runtime")
        self._channels = {}
        for topic, (name, schema) in TOPICS.items():
            schema_id = self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(topic, "json", schema_id)
        self._events = FlightRecorder(_Lines(self))
        self._t0_ns = time.time_ns()
        self._log_ns = self._t0_ns
        self._robot = None
        self._path = path
        self._error: BaseException | None = None
        # the tick thread only queues messages: writing (chunking, compression, the disk) happens here
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write, name="mcap-writer", daemon=True)
        self._thread.start()

    def put_raw(self, topic: str, data: bytes) -> None:
        self._queue.put((self._channels[topic], self._log_ns, data))

    def _write(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue   # keep draining; stop() reports the error
            channel, log_ns, data = item
            try:
                self._writer.add_message(channel, log_ns, data, log_ns)
            except BaseException as exc:  # noqa: BLE001 - a full disk, say: reported by stop()
                self._error = exc

    def put(self, topic: str, message: dict[str, Any]) -> None:
        self.put_raw(topic, json.dumps(message, separators=(",", ":")).encode())

    def start(self, tree, context) -> None:
        services = getattr(context, "services", {})
        robot = services.get("robot")
        self._robot = robot if callable(getattr(robot, "state", None)) else None
        hri = services.get("hri")
        if callable(getattr(hri, "add_listener", None)):
            hri.add_listener(lambda request: self.put("/hri", to_jsonable(request)))
        vision = services.get("vision")
        if callable(getattr(vision, "add_listener", None)) and callable(getattr(vision, "debug_jpeg", None)):
            vision.add_listener(lambda snapshot: self._record_vision(vision, snapshot))
        self._at(context.clock.now())
        self._events.start(tree, context)
        self._record_robot()

    def tick(self, tree, tick_count: int, now: float) -> None:
        self._at(now)
        self._events.tick(tree, tick_count, now)
        self._record_robot()

    def stop(self, tree, status) -> None:
        self._events.stop(tree, status)
        self._queue.put(None)
        self._thread.join()
        try:
            if self._error is None:
                self._writer.finish()
        finally:
            self._file.close()
        if self._error is not None:
            raise UserError(f"--record {self._path}: writing the recording failed: {self._error}")

    def _at(self, now: float) -> None:
        self._log_ns = self._t0_ns + int(now * 1e9)

    def _stamp(self) -> dict[str, int]:
        sec, nsec = divmod(self._log_ns, 1_000_000_000)
        return {"sec": sec, "nsec": nsec}

    def _transform(self, child: str, position, quaternion) -> None:
        x, y, z = (float(v) for v in position)
        qx, qy, qz, qw = (float(v) for v in quaternion)
        self.put("/tf", {"timestamp": self._stamp(), "parent_frame_id": "base", "child_frame_id": child,
                         "translation": {"x": x, "y": y, "z": z}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}})

    def _record_vision(self, vision, snapshot: dict) -> None:
        """After each processed frame (in the thread that processed it): the image and the objects."""
        jpeg = vision.debug_jpeg()
        if jpeg is not None:
            self.put("/camera/wrist", {"timestamp": self._stamp(), "frame_id": "wrist_cam", "format": "jpeg",
                                       "data": base64.b64encode(jpeg).decode()})
        self.put("/vision/objects", to_jsonable(snapshot))
        for obj in snapshot.get("objects", []):
            self._transform(obj["name"], obj["position"], obj["quaternion"])

    def _record_robot(self) -> None:
        if self._robot is None:
            return
        state = self._robot.state()
        t = float(state.time)
        self.put("/robot/joints", {"time": t, "name": JOINTS, "position": [float(q) for q in state.joints]})
        self.put("/robot/gripper", {"time": t, "position": float(state.gripper)})
        self._transform("tcp", state.position, state.orientation)


def read_events(path: str | Path) -> list[str]:
    """The /bt/events records of a recording, as the lines of a JSONL flight log."""
    try:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader
    except ImportError:
        raise UserError(f"{path}: reading MCAP needs the mcap package: pip install 'bt-runtime[record]'") from None
    with open(path, "rb") as stream:
        try:
            return [message.data.decode() for _, _, message in
                    make_reader(stream).iter_messages(topics=["/bt/events"], log_time_order=False)]
        except (McapError, ValueError, EOFError) as exc:
            raise UserError(f"{path}: not a readable MCAP recording: {exc}") from None
