"""Vision as a process on the bus: objects messages from a real camera (`bt-runtime serve vision`) or from
the simulated wrist camera inside the driver process (`bt-runtime serve driver --robot sim --vision`).

Both publish `messages.message("objects", frame="base", **VisionService.snapshot())` on
`<prefix>/vision/objects` after every processed frame. The wrist camera's pose is T_base_tcp @ T_tcp_cam
(perception/config/hand_eye.yaml): a real camera takes T_base_tcp from the driver's state messages and
publishes nothing while they are missing or stale; the simulated one reads the arm in the same process.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from bt_runtime.bus import messages
from bt_runtime.bus.session import BusError
from bt_runtime.core.clock import WallClock
from bt_runtime.util.errors import UserError
from bt_runtime.util.logthrottle import ThrottledWarning

from .camera import CameraSource, parse_camera_matrix, parse_numbers
from .frames import make_T
from .glossary import Glossary
from .hand_eye import Extrinsics, load_hand_eye
from .service import VisionService

log = logging.getLogger("perception.serve")

WRIST_CAMERA = "wrist_cam"
SIM_RESOLUTION = (640, 480)
STATE_MAX_AGE = 0.2   # s: an older robot state is not used to place objects
WARN_EVERY = 5.0      # s between repeated warnings about the same problem


def objects_publisher(bus: Any) -> Callable[[dict], None]:
    """A VisionService listener that puts each snapshot on the bus as an objects message."""
    def publish(snapshot: dict) -> None:
        try:
            bus.put(bus.keys.vision_objects, messages.message("objects", frame="base", **snapshot))
        except BusError as exc:  # the bus is closing under us: nobody left to tell
            log.debug("objects not published: %s", exc)
    return publish


def wrist_extrinsics(hand_eye: str | None = None, camera: str = WRIST_CAMERA) -> Extrinsics:
    """The hand-eye extrinsics of `camera` from a hand-eye file (the project's by default)."""
    cameras = load_hand_eye(hand_eye)
    if camera not in cameras:
        raise UserError(f"hand-eye file {hand_eye or 'perception/config/hand_eye.yaml'}: no camera '{camera}'; "
                        f"cameras: {', '.join(cameras)}")
    return cameras[camera]


class WristPose:
    """T_base_tcp from the driver's state messages on the bus; None when missing or older than `max_age`
    seconds (`problem` then says why)."""

    def __init__(self, bus: Any, max_age: float = STATE_MAX_AGE, clock: Callable[[], float] = time.monotonic):
        self.bus, self.max_age, self.clock = bus, max_age, clock
        self._pose: np.ndarray | None = None
        self._received = 0.0
        self.problem: str | None = None
        self._subscription = bus.subscribe(bus.keys.state, self._on_state, kind="state")

    def _on_state(self, msg: dict) -> None:
        self._pose, self._received = make_T(msg["position"], msg["orientation"]), self.clock()

    def __call__(self) -> np.ndarray | None:
        pose, age = self._pose, self.clock() - self._received
        if pose is None:
            self.problem = f"no robot state on {self.bus.keys.state} yet (is the driver running?)"
        elif age > self.max_age:
            self.problem = f"the robot state on {self.bus.keys.state} is {age:.2f} s old (driver silent?)"
        else:
            self.problem = None
            return pose
        return None

    def close(self) -> None:
        self._subscription.undeclare()


UNKNOWN_POSE = np.full((4, 4), np.nan)  # what a camera pose function gives when it cannot tell


def camera_pose_fn(extrinsics: Extrinsics, wrist: WristPose) -> Callable[[], np.ndarray]:
    """T_base_cam at capture time: fixed for a camera on the base, else the wrist pose times the
    extrinsics; UNKNOWN_POSE (NaN) while the wrist pose is stale (the camera still delivers the frame)."""
    if extrinsics.parent == "base":
        return extrinsics.camera_pose_fn()

    def T_base_cam() -> np.ndarray:
        T_base_tcp = wrist()
        return UNKNOWN_POSE if T_base_tcp is None else T_base_tcp @ extrinsics.T_parent_cam
    return T_base_cam


def open_camera(kind: str, pose_fn: Callable[[], np.ndarray], *, device: str = "0",
                camera_matrix: str | None = None, dist: str | None = None, width: int | None = None,
                height: int | None = None) -> CameraSource:
    """A real camera: `opencv` (cv2.VideoCapture of `device`, intrinsics "FX,FY,CX,CY") or `realsense`.
    CameraError (a UserError) when it cannot be opened."""
    if kind == "realsense":
        from .realsense_camera import RealSenseCamera

        return RealSenseCamera(width or 640, height or 480, T_base_cam_fn=pose_fn)
    if kind != "opencv":
        raise UserError(f"--camera: expected opencv or realsense, got '{kind}'")
    if not camera_matrix:
        raise UserError("--camera opencv: --camera-matrix FX,FY,CX,CY is required (the camera's calibration)")
    K = parse_camera_matrix(camera_matrix)
    coeffs = parse_numbers(dist, "--dist", (4, 5, 8)) if dist else None
    from .opencv_camera import OpenCVCamera

    return OpenCVCamera(int(device) if device.isdigit() else device, K, coeffs, width, height, T_base_cam_fn=pose_fn)


def serve_camera(service: VisionService, bus: Any, rate_hz: float = 10.0,
                 problem: Callable[[], str | None] | None = None, should_stop: Callable[[], bool] = lambda: False,
                 ) -> int:
    """Process frames at `rate_hz` and publish each snapshot until `should_stop()` (or KeyboardInterrupt);
    the number of snapshots published. A frame without a known camera pose (None or NaN: the robot state
    is stale) is read, so the camera's queue does not fill with old frames, but neither processed nor
    published: a warning says why (`problem()`), again every WARN_EVERY seconds while it lasts."""
    publish = objects_publisher(bus)
    published, stale = 0, False
    warn = ThrottledWarning(log, WARN_EVERY)
    pace = WallClock()
    try:
        while not should_stop():
            frame = service.camera.read()
            if frame.T_base_cam is None or not np.isfinite(frame.T_base_cam).all():
                why = (problem() if problem else None) or f"camera '{frame.camera}' gave no pose"
                warn("pose", f"no objects published: {why}")
                stale = True
            else:
                if stale:
                    log.warning("camera pose known again: publishing objects")
                    warn.reset("pose")
                    stale = False
                service.process(frame)
                publish(service.snapshot())
                published += 1
            pace.wait(1.0 / rate_hz)
    except KeyboardInterrupt:
        pass
    return published


class SimVision:
    """The simulated wrist camera inside the driver process, publishing objects every `period` seconds of
    simulation time.

    `after_step()` runs in the simulation's thread (between steps, under the driver's lock): when a frame
    is due and the renderer is idle it copies the simulation state and the camera pose (TCP pose times
    the hand-eye extrinsics) and wakes a worker thread, which renders, detects and publishes. The driver's
    state loop only pays for the copy; a frame that is due while the last one is still being processed is
    skipped. The worker owns the OpenGL context (EGL contexts are current in one thread)."""

    def __init__(self, cell: Any, robot: Any, bus: Any, period: float = 0.1, glossary: Glossary | None = None,
                 extrinsics: Extrinsics | None = None, resolution: tuple[int, int] = SIM_RESOLUTION):
        import mujoco

        self._mujoco, self.cell, self.robot, self.period = mujoco, cell, robot, period
        self.extrinsics = extrinsics or wrist_extrinsics()
        self._copy = mujoco.MjData(cell.model)
        self._T_base_cam = np.eye(4)
        self._due = -np.inf
        self._idle, self._wake, self._stop = threading.Event(), threading.Event(), threading.Event()
        self.frames = 0
        self.error: BaseException | None = None
        self.service: VisionService | None = None
        started = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(bus, glossary, resolution, started),
                                        name="sim-vision", daemon=True)
        self._thread.start()
        started.wait()
        if self.error is not None:
            raise self.error

    def _run(self, bus: Any, glossary: Glossary | None, resolution: tuple[int, int], started: threading.Event):
        from .mujoco_camera import MujocoCamera

        try:
            camera = MujocoCamera(self.cell.model, self._copy, WRIST_CAMERA, *resolution,
                                  T_base_cam_fn=lambda: self._T_base_cam)
            self.service = VisionService(camera, glossary)
            self.service.add_listener(objects_publisher(bus))
        except Exception as exc:  # noqa: BLE001 - reported to the constructor's caller
            self.error = exc
            started.set()
            return
        self._idle.set()
        started.set()
        try:
            while self._wake.wait() and not self._stop.is_set():
                self._wake.clear()
                try:
                    self.service.step()
                    self.frames += 1
                except Exception as exc:  # kept: the driver goes on serving, clients see vision go stale
                    self.error = exc
                    log.exception("simulated vision stopped")
                    return
                self._idle.set()
        finally:
            camera.close()

    def after_step(self) -> None:
        """Hand a frame to the worker if one is due (simulation time) and the worker is idle."""
        now = self.cell.time
        if now < self._due or not self._idle.is_set():
            return
        state = self.robot.state()
        self._T_base_cam = make_T(state.position, state.orientation) @ self.extrinsics.T_parent_cam
        self._mujoco.mj_copyData(self._copy, self.cell.model, self.cell.data)
        self._due = now + self.period
        self._idle.clear()
        self._wake.set()

    def stepping(self, step: Callable[[float], None]) -> Callable[[float], None]:
        """`step` (the simulation's clock.wait), then `after_step()`."""
        def step_and_look(period: float) -> None:
            step(period)
            self.after_step()
        return step_and_look

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5.0)
