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
  /trajectory/planned   `foxglove.PosesInFrame`: each trajectory handed to the robot's `execute` (a
                  skill's, MoveTo's plan) when the robot accepts it; a `move_to` the driver plans itself
                  (the xArm's) as its start and target, the straight line the driver follows
  /trajectory/executed  `foxglove.PosesInFrame`: the TCP poses sampled while that motion ran, published
                  when it ends (done, stopped, failed) or when the recording closes
Camera and objects come from a vision service of this process that offers `add_listener` and
`debug_jpeg` (perception's VisionService); with vision on the bus (a `services["bus"]` and a vision
service without listeners: `serve vision`, `serve driver --sim --vision`, `xarm-emulator --vision`) the
objects messages are recorded from the bus instead (there are no frames in this process then).
Messages are appended to a list on the tick thread (and the threads of vision, the bus and the driver's
server); a thread of the recorder's own takes the list every WRITE_PERIOD and writes it, so that a tick
neither waits for the disk nor wakes a thread per message.
Log times are the run clock's time after the wall-clock time the run started (ns), so that every topic
lines up on one timeline; a recording without a tree (`serve driver --record`, `sample_every`) stamps
the wall clock. The robot is read by duck typing (`state()`, `execute`, `move_to`): the core imports no
drivers. To see the trajectories, `watch_robot` wraps the robot's `execute` and `move_to` on the
instance (so the driver's own `move_to` -> `execute` is seen too) and `close` unwraps them.
"""

from __future__ import annotations

import base64
import json
import logging
import threading
import time
from pathlib import Path
from typing import Any

from .errors import UserError
from .jsonsafe import to_jsonable
from .logthrottle import ThrottledWarning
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
_VECTOR = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUATERNION = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
POSES_IN_FRAME_SCHEMA = {  # Foxglove's foxglove.PosesInFrame, JSON encoding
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
log = logging.getLogger("bt_runtime.mcap_recorder")
JOINTS = [f"joint{i}" for i in range(1, 7)]
WRITE_PERIOD = 0.1  # s between the writer thread's turns
STATE_PERIOD = 0.04  # s of run time between the robot's samples in a run (reading the state is most of the cost)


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
    """A runner observer writing the run (tree, blackboard, robot state) to an MCAP file at `path`.

    Without a tree (`serve driver --record`): `watch_robot`, `sample_every`, then `close`."""

    def __init__(self, path: str | Path):
        writer = _writer_module()
        try:
            self._file = open(path, "wb")  # noqa: SIM115 (closed in close)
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
        self._log_ns: int | None = None   # the run clock's time of the tick; None: the wall clock
        self._sampled_at = -float("inf")  # the run clock's time of the last robot sample
        self._robot = None
        self._motions = _Motions(self)
        self._undo: list = []             # what close() takes back: listeners, subscriptions, wrappers
        self._sampler: threading.Thread | None = None
        self._closing = threading.Event()
        self._path = path
        self._error: BaseException | None = None
        # the tick thread only appends messages: writing (chunking, compression, the disk) happens here
        self._pending: list[tuple[int, int, bytes]] = []
        self._pending_lock = threading.Lock()
        self._written = threading.Event()   # set: the writer's last turn
        self._thread = threading.Thread(target=self._write, name="mcap-writer", daemon=True)
        self._thread.start()

    def _now_ns(self) -> int:
        return time.time_ns() if self._log_ns is None else self._log_ns

    def put_raw(self, topic: str, data: bytes) -> None:
        item = (self._channels[topic], self._now_ns(), data)
        with self._pending_lock:
            self._pending.append(item)

    def _write(self) -> None:
        last = False
        while not last:
            last = self._written.wait(WRITE_PERIOD)
            with self._pending_lock:
                batch, self._pending = self._pending, []
            try:
                for channel, log_ns, data in batch if self._error is None else ():  # after an error: dropped
                    self._writer.add_message(channel, log_ns, data, log_ns)
            except BaseException as exc:  # noqa: BLE001 - a full disk, say: reported by close()
                self._error = exc

    def put(self, topic: str, message: dict[str, Any]) -> None:
        self.put_raw(topic, json.dumps(message, separators=(",", ":")).encode())

    # -- the runner's observer ------------------------------------------------------------------------
    def start(self, tree, context) -> None:
        services = getattr(context, "services", {})
        self._at(context.clock.now())
        robot = services.get("robot")
        if callable(getattr(robot, "state", None)):
            self.watch_robot(robot)
        hri = services.get("hri")
        if callable(getattr(hri, "add_listener", None)):
            hri.add_listener(lambda request: self.put("/hri", to_jsonable(request)))
        vision = services.get("vision")
        if callable(getattr(vision, "add_listener", None)) and callable(getattr(vision, "debug_jpeg", None)):
            vision.add_listener(lambda snapshot: self._record_vision(vision, snapshot))
        elif vision is not None and "bus" in services:
            self.watch_bus_vision(services["bus"])
        self._events.start(tree, context)
        self._sampled_at = context.clock.now()
        self.record_robot()

    def tick(self, tree, tick_count: int, now: float) -> None:
        self._at(now)
        self._events.tick(tree, tick_count, now)
        if now - self._sampled_at >= STATE_PERIOD - 1e-9:
            self._sampled_at = now
            self.record_robot()

    def stop(self, tree, status) -> None:
        self._events.stop(tree, status)
        self.record_robot()   # where the robot ended
        self.close()

    def _at(self, now: float) -> None:
        self._log_ns = self._t0_ns + int(now * 1e9)

    # -- sources --------------------------------------------------------------------------------------
    def watch_robot(self, robot) -> None:
        """Record `robot`'s state at each `record_robot()` and the trajectories its `execute` and
        `move_to` accept (planned), with the TCP poses sampled while each runs (executed)."""
        self._robot = robot
        for name in ("execute", "move_to"):
            if callable(getattr(robot, name, None)):
                setattr(robot, name, self._motions.wrap(robot, name, getattr(robot, name)))
                self._undo.append(lambda name=name: robot.__dict__.pop(name, None))

    def watch_bus_vision(self, bus) -> None:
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
        """End the recording: sources released, running motions' executed paths published, file finished."""
        self._closing.set()
        if self._sampler is not None:
            self._sampler.join()
        for undo in reversed(self._undo):
            undo()
        self._motions.finish_all()
        self._written.set()
        self._thread.join()
        try:
            if self._error is None:
                self._writer.finish()
        finally:
            self._file.close()
        if self._error is not None:
            raise UserError(f"--record {self._path}: writing the recording failed: {self._error}")

    # -- messages -------------------------------------------------------------------------------------
    def _stamp(self) -> dict[str, int]:
        sec, nsec = divmod(self._now_ns(), 1_000_000_000)
        return {"sec": sec, "nsec": nsec}

    def _transform(self, child: str, position, quaternion) -> None:
        x, y, z = (float(v) for v in position)
        qx, qy, qz, qw = (float(v) for v in quaternion)
        self.put("/tf", {"timestamp": self._stamp(), "parent_frame_id": "base", "child_frame_id": child,
                         "translation": {"x": x, "y": y, "z": z}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}})

    def put_poses(self, topic: str, positions, orientations) -> None:
        """A path of TCP poses in the base frame as a foxglove.PosesInFrame on `topic`."""
        poses = [{"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
                  "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}}
                 for p, q in zip(positions, orientations, strict=True)]
        self.put(topic, {"timestamp": self._stamp(), "frame_id": "base", "poses": poses})

    def _record_vision(self, vision, snapshot: dict) -> None:
        """After each processed frame (in the thread that processed it): the image and the objects."""
        jpeg = vision.debug_jpeg()
        if jpeg is not None:
            self.put("/camera/wrist", {"timestamp": self._stamp(), "frame_id": "wrist_cam", "format": "jpeg",
                                       "data": base64.b64encode(jpeg).decode()})
        self._record_objects(snapshot)

    def _record_objects(self, snapshot: dict) -> None:
        self.put("/vision/objects", {"time": snapshot["time"], "objects": to_jsonable(snapshot["objects"]),
                                     "unknown_ids": to_jsonable(snapshot.get("unknown_ids", []))})
        for obj in snapshot["objects"]:
            if "position" in obj and "quaternion" in obj:   # a publisher may send positions alone
                self._transform(obj["name"], obj["position"], obj["quaternion"])

    def record_robot(self) -> None:
        """The watched robot's state now (joints, gripper, the TCP transform); nothing without a robot."""
        if self._robot is None:
            return
        state = self._robot.state()
        t = float(state.time)
        self.put("/robot/joints", {"time": t, "name": JOINTS, "position": [float(q) for q in state.joints]})
        self.put("/robot/gripper", {"time": t, "position": float(state.gripper)})
        self._transform("tcp", state.position, state.orientation)
        self._motions.sampled(state)


class _Motions:
    """The motions the watched robot accepted: each one's planned path, and its executed one collected
    from the state samples while it runs. `execute` may come from another thread (the driver's server)."""

    def __init__(self, recorder: McapRecorder):
        self.recorder = recorder
        self._running: list[tuple[Any, list, list]] = []   # (motion, positions, orientations)
        self._lock = threading.Lock()
        self._executed = threading.local()               # count: executes recorded in this thread

    def wrap(self, robot, name: str, method):
        """`method` (the robot's `execute` or `move_to`) recording the motion it starts: an execute's
        trajectory; a move_to's start and target unless it called the (wrapped) execute itself."""
        def recorded(first, *args, **kwargs):
            local = self._executed
            before, state = getattr(local, "count", 0), robot.state()   # where the motion starts
            motion = method(first, *args, **kwargs)
            if name == "execute":
                local.count = getattr(local, "count", 0) + 1
                self._accepted(motion, first.position, first.orientation, state)
            elif getattr(local, "count", 0) == before:
                target = args[0] if args else kwargs["orientation"]
                self._accepted(motion, [state.position, first], [state.orientation, target], state)
            return motion
        return recorded

    def _accepted(self, motion, positions, orientations, state) -> None:
        self.recorder.put_poses("/trajectory/planned", positions, orientations)
        with self._lock:
            self._running.append((motion, [state.position], [state.orientation]))

    def sampled(self, state) -> None:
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
