"""Service provider (entry point `vision` of the group bt_runtime.services): "glossary" and "vision".

- "glossary": the object glossary (option or env `BT_RUNTIME_GLOSSARY`, default the project's).
- "vision" on a simulated cell (the backend has "sim"): a `LockstepVision` on the wrist camera, whose
  pose is the arm's TCP pose times the hand-eye extrinsics (option `hand_eye` or env
  `BT_RUNTIME_HAND_EYE`, default the project's file). The simulated camera is mounted where that file
  says, off by the randomised cell's mount error if there is one (service "randomization", see
  drivers/sim/randomize.py, which also gives the believed intrinsics and the detection noise). It renders
  only when a node asks and the latest frame is older than `period` of simulation time (10 Hz by
  default), which keeps CI fast.
- "vision" on other backends only when a camera is configured (option or env `BT_RUNTIME_CAMERA`:
  `realsense` or an OpenCV device index / path with `BT_RUNTIME_CAMERA_MATRIX=fx,fy,cx,cy`); it then runs
  in its own thread. Without one there is no vision service and nodes that need it fail saying so.
A backend that already has a "vision" service (a remote one on the bus) keeps it.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

from bt_runtime.core.backend import service_provider, settings
from bt_runtime.util.errors import UserError

from .glossary import load_glossary
from .hand_eye import load_hand_eye
from .service import VisionService, fulfil

if TYPE_CHECKING:
    from .mujoco_camera import MujocoCamera

SIM_CAMERA = "wrist_cam"
SIM_RESOLUTION = (640, 480)
SIM_PERIOD = 0.1  # s of simulation time between renders at most


class LockstepVision(VisionService):
    """A VisionService that processes a frame on demand (`refresh`), at most every `period` seconds of
    the camera's clock; the simulation does not pay for images nobody looks at."""

    camera: MujocoCamera   # it captures the simulation's state and develops it apart

    def __init__(self, camera: MujocoCamera, glossary=None, *, period: float = SIM_PERIOD, realtime: bool = False,
                 **kwargs):
        super().__init__(camera, glossary, **kwargs)
        self.period = period
        self._last_step: float | None = None
        self._detector: ThreadPoolExecutor | None = None
        self._detecting: Future | None = None
        self._background = False
        if realtime:   # a run in real time will refresh in the background: its renderer is made now
            self._start_detector()

    def _start_detector(self) -> ThreadPoolExecutor:
        """The detector's thread, its renderer made there first (a context's first render costs about half a
        second under load: not while a node waits for a frame)."""
        self._detector = ThreadPoolExecutor(max_workers=1, thread_name_prefix="marker-detector")
        self._detector.submit(self.camera.develop, self.camera.capture())
        return self._detector

    def refresh(self, background: bool = False) -> None:
        """Take a frame if the latest is older than `period` and process it. `background` (a run in real
        time): the simulation's state is captured here, on the caller's thread, which also steps it (a copy
        of the MjData, about a millisecond), and the frame is rendered and its markers detected in a thread
        of their own, one frame at a time, so that the tick is held for neither; the objects are updated
        when it ends. Otherwise all at once, on the caller's thread, so that a stepped run repeats exactly."""
        self._background = background
        if self._detecting is not None and self._detecting.done():
            done, self._detecting = self._detecting, None
            done.result()   # a failed detection is raised here, on the caller's thread
        now = self.now()
        if self._last_step is not None and 0 <= now - self._last_step < self.period - 1e-9:  # time may go back
            return
        if not background:
            self._last_step = now
            self.step()
        elif self._detecting is None:
            self._last_step = now
            detector = self._detector or self._start_detector()
            capture = self.camera.capture()
            self._detecting = detector.submit(lambda: self.process(self.camera.develop(capture)))

    def measure(self, fn, after: float) -> Future:
        """As VisionService.measure; in a stepped run, the frame just processed serves if it is recent
        enough, and `fn` runs here and now (the frame is taken on the tick thread anyway, and the run
        repeats exactly)."""
        with self._lock:
            last = self._last
        if self._background or last is None or last[0].timestamp < after:
            return super().measure(fn, after)
        request: Future = Future()
        fulfil(request, fn, last[0])
        return request

    def close(self) -> None:
        if self._detector is not None:
            self._detector.submit(self.camera.close_local)   # its renderer, on its own thread
            self._detector.shutdown(wait=True)
            self._detector = None
        super().close()


def _option(options: dict[str, Any], key: str, env: str) -> Any:
    return options.get(key) or os.environ.get(env) or None


@service_provider(provides=("glossary", "vision"), requires=("sim", "robot", "randomization"))
def provide(backend, options: dict[str, Any]) -> None:
    glossary = load_glossary(_option(options, "glossary", "BT_RUNTIME_GLOSSARY"))
    services = backend.services
    services.setdefault("glossary", glossary)
    if "vision" in services:
        return
    if "sim" in services:
        realtime = bool(settings(options).get("realtime"))   # `run --realtime`: frames in the background
        services["vision"] = _sim_vision(services["sim"], services["robot"], glossary,
                                         _hand_eye(options, SIM_CAMERA), services.get("randomization"), realtime)
        return
    camera = _option(options, "camera", "BT_RUNTIME_CAMERA")
    if camera:
        vision = VisionService(_real_camera(str(camera), services.get("robot")), glossary)
        vision.start()
        services["vision"] = vision


def _tcp_pose_fn(robot):
    from .frames import make_T

    def T_base_tcp():
        state = robot.state()
        return make_T(state.position, state.orientation)
    return T_base_tcp


def _hand_eye(options: dict[str, Any], camera: str):
    """The wrist camera's extrinsics from the hand-eye file (option `hand_eye`, env, or the project's)."""
    hand_eye = load_hand_eye(_option(options, "hand_eye", "BT_RUNTIME_HAND_EYE"))
    if camera not in hand_eye and len(hand_eye) != 1:
        raise UserError(f"hand-eye config: no '{camera}' entry for the wrist camera "
                        f"(entries: {', '.join(hand_eye) or 'none'})")
    return hand_eye.get(camera) or next(iter(hand_eye.values()))


def _sim_vision(cell, robot, glossary, extrinsics, scenario=None, realtime: bool = False) -> LockstepVision:
    """The wrist camera of the simulated cell: mounted as `extrinsics` say (times the scenario's mount
    error), seen through the scenario's believed intrinsics and detection noise."""
    import mujoco

    from .markers import MarkerNoise
    from .mujoco_camera import MujocoCamera, mount_camera

    if extrinsics.parent != "tcp":
        raise UserError(f"hand-eye config: the simulated wrist camera rides on the tcp, not the {extrinsics.parent}")
    T_mount = extrinsics.T_parent_cam if scenario is None else extrinsics.T_parent_cam @ scenario.T_mount_error
    mount_camera(cell.model, SIM_CAMERA, "tcp", T_mount)
    mujoco.mj_forward(cell.model, cell.data)
    noise = None
    if scenario is not None and (scenario.level.corner_px or scenario.level.dropout_pct):
        noise = MarkerNoise(scenario.level.corner_px, scenario.level.dropout_pct / 100, seed=scenario.seed)
    camera = MujocoCamera(cell.model, cell.data, SIM_CAMERA, *SIM_RESOLUTION,
                          T_base_cam_fn=extrinsics.camera_pose_fn(_tcp_pose_fn(robot)),
                          believed_K=None if scenario is None else scenario.believed_K)
    return LockstepVision(camera, glossary, noise=noise, realtime=realtime)


def _real_camera(spec: str, robot):
    extrinsics = _hand_eye({}, SIM_CAMERA)
    pose_fn = extrinsics.camera_pose_fn(_tcp_pose_fn(robot) if robot is not None else None)
    if spec == "realsense":
        from .realsense_camera import RealSenseCamera

        return RealSenseCamera(T_base_cam_fn=pose_fn)
    matrix = os.environ.get("BT_RUNTIME_CAMERA_MATRIX")
    if not matrix:
        raise UserError(f"camera '{spec}': an OpenCV camera needs its intrinsics in BT_RUNTIME_CAMERA_MATRIX=fx,fy,cx,cy")
    from .camera import parse_camera_matrix
    from .opencv_camera import OpenCVCamera

    K = parse_camera_matrix(matrix, "BT_RUNTIME_CAMERA_MATRIX")
    device = int(spec) if spec.isdigit() else spec
    return OpenCVCamera(device, K, T_base_cam_fn=pose_fn)
