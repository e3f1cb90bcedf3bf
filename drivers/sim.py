"""The MuJoCo xArm6 cell (`SimCell`) and the simulated arm (`SimRobot`).

The cell owns the model and data, steps physics in control periods of 10 ms (each period: the robot's
controller sets the servo targets, physics steps, the liquid is updated) and answers the ground-truth
questions an evaluation asks (object poses, drops in the glass and spilled, caps and lid, what the gripper
holds). It also plays the person for the human-helper tasks (`remove_cap`, `put_lid`, ...).

SimRobot follows checked trajectories with the joint position servos: every trajectory is resampled at the
control period, solved by IK once before it starts (that is the joint-limit check too), and each period the
servo target is the interpolated joint position plus velocity feed-forward (kv/kp times the joint velocity),
which removes the servo's velocity lag.
"""

from __future__ import annotations

from pathlib import Path as FilePath

import cv2
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from . import kinematics, scene
from .execution import Path, as_path, check_trajectory, plan_move, retime, stop_path
from .liquid import Liquid
from .robot import Limits, Motion, Robot, RobotError, RobotState, TrajectoryRefused

ASSETS = FilePath(__file__).parent / "assets"
TAG_IDS = (1, 2, 3, 10, 11, 20, 21, 30)
TAG_CELL_PIXELS = 16      # texture pixels per marker cell: 6 cells of black square, one white cell round it
CONTROL_DT = 0.01
GRIPPER_OPEN_M = 0.085    # finger opening at 850 vendor units
START_TOLERANCE = (0.01, 0.05)  # m, rad: how far a trajectory may start from the commanded pose
OBJECTS = ("red_cube", "green_cube", "blue_cube", "basket", "tray", "bottle_a", "bottle_b", "glass",
           "bottle_a_cap", "bottle_b_cap", "glass_lid")
CAPS = {"bottle_a": "bottle_a_cap", "bottle_b": "bottle_b_cap", "glass": "glass_lid"}
PARKED_CAPS = {"bottle_a_cap": (-0.08, 0.55), "bottle_b_cap": (-0.04, 0.55), "glass_lid": (0.02, 0.55)}
HANDED_OVER = (0.75, -0.58)  # the person's corner of the table, outside the arm's workspace


def tag_png(tag_id: int) -> bytes:
    """A DICT_4X4_50 marker with a white margin of one cell on each side, as PNG bytes (128 x 128)."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, (dictionary.markerSize + 2) * TAG_CELL_PIXELS)
    m = TAG_CELL_PIXELS
    image = cv2.copyMakeBorder(marker, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
    ok, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    assert ok
    return png.tobytes()


def load_model(scene_file: str | None = None) -> mujoco.MjModel:
    """Compile a scene (a name in drivers/assets or a path; default the full cell) with generated tags."""
    path = FilePath(scene_file) if scene_file and FilePath(scene_file).suffix == ".xml" else \
        ASSETS / f"{scene_file or 'scene'}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"scene '{scene_file}': no file {path}")
    assets = {f"tag_{i}.png": tag_png(i) for i in TAG_IDS}
    return mujoco.MjModel.from_xml_path(str(path), assets)


def _pose_T(data: mujoco.MjData, body: str) -> np.ndarray:
    """T_base_body of a body (the world frame is the base frame)."""
    T = np.eye(4)
    T[:3, :3] = data.body(body).xmat.reshape(3, 3)
    T[:3, 3] = data.body(body).xpos
    return T


def _quat_xyzw(xmat) -> np.ndarray:
    return Rotation.from_matrix(np.asarray(xmat).reshape(3, 3)).as_quat()


class SimCell:
    """The simulated cell: model, data, stepping, rendering and ground truth."""

    def __init__(self, scene_file: str | None = None, seed: int | None = None):
        self.model = load_model(scene_file)
        self.data = mujoco.MjData(self.model)
        self._substeps = max(1, round(CONTROL_DT / self.model.opt.timestep))
        self._pending = 0.0
        self._controllers: list = []
        self._renderers: dict = {}
        self._pads = {self.model.geom("left_pad").id, self.model.geom("right_pad").id}
        self.liquid = Liquid(self.model, self.data)
        self.reset(seed)

    # -- time ---------------------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Objects placed by `seed` (nominal layout for None), caps and lid on, bottles full, arm at HOME."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:6] = kinematics.HOME
        self.data.ctrl[:6] = kinematics.HOME
        self.data.ctrl[6] = GRIPPER_OPEN_M
        self.data.qpos[6:8] = GRIPPER_OPEN_M / 2
        self.seed = seed
        scene.apply(self.model, self.data, scene.layout(None if seed is None else np.random.default_rng(seed)))
        self.data.eq_active[:] = 1
        self.liquid.reset()
        mujoco.mj_forward(self.model, self.data)
        for controller in self._controllers:
            controller.reset()

    def add_controller(self, controller) -> None:
        """`controller.control(time)` runs before every control period's physics; `reset()` on reset."""
        self._controllers.append(controller)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, dt: float) -> None:
        """Advance the simulation by `dt` seconds (whole control periods; the remainder carries over)."""
        self._pending += dt
        while self._pending >= CONTROL_DT - 1e-9:
            for controller in self._controllers:
                controller.control(self.data.time)
            mujoco.mj_step(self.model, self.data, self._substeps)
            self.liquid.update(CONTROL_DT)
            self._pending -= CONTROL_DT

    # -- ground truth -------------------------------------------------------------------------------------
    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and orientation (4,) xyzw of an object body (see OBJECTS) or a site (`human`)."""
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0:
            body = self.data.body(name)
            return body.xpos.copy(), _quat_xyzw(body.xmat)
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name) >= 0:
            site = self.data.site(name)
            return site.xpos.copy(), _quat_xyzw(site.xmat)
        raise KeyError(f"no object or site named '{name}' in the cell")

    def held(self) -> str | None:
        """The object both finger pads touch, or None."""
        touching: dict[str, set[int]] = {}
        for c in self.data.contact[:self.data.ncon]:
            for pad, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if pad in self._pads:
                    root = self.model.body(self.model.geom_bodyid[other]).name
                    touching.setdefault(root, set()).add(pad)
        both = [name for name, pads in touching.items() if pads == self._pads]
        return both[0] if both else None

    def is_capped(self, container: str) -> bool:
        """Whether a bottle's cap or the glass's lid is on."""
        return bool(self.data.eq_active[self.model.equality(CAPS[container]).id])

    @property
    def in_glass(self) -> int:
        return self.liquid.in_glass

    @property
    def spilled(self) -> int:
        return self.liquid.spilled

    def remaining(self, bottle: str) -> int:
        return self.liquid.remaining[bottle]

    def tag_poses(self) -> list[tuple[int, np.ndarray]]:
        """Every tag quad as (tag id, T_base_tag 4x4); the tag's z is the outward normal of its face."""
        out = []
        for g in range(self.model.ngeom):
            mat = self.model.geom_matid[g]
            if mat >= 0 and self.model.material(mat).name.startswith("tag"):
                T = np.eye(4)
                T[:3, :3] = self.data.geom_xmat[g].reshape(3, 3)
                T[:3, 3] = self.data.geom_xpos[g]
                out.append((int(self.model.material(mat).name[3:]), T))
        return out

    # -- the person ---------------------------------------------------------------------------------------
    def remove_cap(self, container: str) -> None:
        """The person takes the cap (or the lid) off and puts it down at the table's far corner."""
        part = CAPS[container]
        self.data.eq_active[self.model.equality(part).id] = 0
        x, y = PARKED_CAPS[part]
        scene.set_pose(self.model, self.data, part, np.array([x, y, 0.012]), Rotation.identity())
        mujoco.mj_forward(self.model, self.data)

    def put_cap(self, container: str) -> None:
        """The person puts the cap (or the lid) back on, wherever the container is."""
        part = CAPS[container]
        eq = self.model.equality(part).id
        T = _pose_T(self.data, container)
        pos = T[:3, :3] @ self.model.eq_data[eq][3:6] + T[:3, 3]
        scene.set_pose(self.model, self.data, part, pos, Rotation.from_matrix(T[:3, :3]))
        self.data.eq_active[eq] = 1
        mujoco.mj_forward(self.model, self.data)

    def take(self, name: str) -> None:
        """The person takes `name` out of the gripper and stands it in their corner (a cap that is on stays
        on). Raises ValueError when the gripper does not hold it."""
        if self.held() != name:
            raise ValueError(f"the gripper does not hold {name} (it holds {self.held() or 'nothing'})")
        body = self.model.body(name)
        rest_z = self.model.qpos0[self.model.jnt_qposadr[body.jntadr[0]] + 2]
        cap = CAPS[name] if name in CAPS and self.is_capped(name) else None
        T_obj_cap = None if cap is None else np.linalg.inv(_pose_T(self.data, name)) @ _pose_T(self.data, cap)
        scene.set_pose(self.model, self.data, name, np.array([*HANDED_OVER, rest_z]), Rotation.identity())
        mujoco.mj_forward(self.model, self.data)
        if T_obj_cap is not None:
            T = _pose_T(self.data, name) @ T_obj_cap
            scene.set_pose(self.model, self.data, cap, T[:3, 3], Rotation.from_matrix(T[:3, :3]))
            mujoco.mj_forward(self.model, self.data)

    # -- cameras ------------------------------------------------------------------------------------------
    def render(self, camera: str = "wrist_cam", width: int = 640, height: int = 480, depth: bool = True):
        """RGB (H, W, 3) uint8 and, if `depth`, depth (H, W) float32 in metres from the named camera."""
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = RgbdRenderer(self.model, width, height)
        return self._renderers[key].render(self.data, camera, depth)

    def camera_matrix(self, camera: str = "wrist_cam", width: int = 640, height: int = 480) -> np.ndarray:
        """OpenCV intrinsics K of a MuJoCo camera: fx = fy = (H/2)/tan(fovy/2), principal point at the centre."""
        f = (height / 2) / np.tan(np.radians(self.model.camera(camera).fovy[0]) / 2)
        # the image centre in OpenCV's pixel coordinates (pixel i spans i-0.5..i+0.5) is (W-1)/2, (H-1)/2
        return np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])

    def camera_pose(self, camera: str = "wrist_cam") -> np.ndarray:
        """T_base_cam of the camera's OpenCV optical frame (MuJoCo's camera frame turned by diag(1,-1,-1))."""
        T = np.eye(4)
        T[:3, :3] = self.data.camera(camera).xmat.reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = self.data.camera(camera).xpos
        return T

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


class RgbdRenderer:
    """Offscreen renderer of one image size: a frame is one render pass whose colour and depth buffers are
    read together (mujoco.Renderer renders the scene a second time, flat-shaded, for depth).

    Depth of that lit pass: transparent geoms (the glass walls) write none, so depth sees through them as
    a depth sensor mostly does through clear glass; against ray casts it is within 0.3 mm at the wrist
    camera's 0.1-0.6 m and about 1 mm at 2 m (the two-pass depth is exact)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        buffer = (model.vis.global_.offwidth, model.vis.global_.offheight)
        if width > buffer[0] or height > buffer[1]:
            raise ValueError(f"image {width}x{height} is larger than the model's offscreen buffer "
                             f"{buffer[0]}x{buffer[1]} (<visual><global offwidth offheight>)")
        self.model = model
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR   # reversed z: 1 at near, 0 at far
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._option, self._camera = mujoco.MjvOption(), mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)

    def render(self, data: mujoco.MjData, camera: str, depth: bool = True):
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres (None unless `depth`), rows top to bottom."""
        cam = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam < 0:
            raise KeyError(f"no camera named '{camera}' in the cell")
        self._camera.fixedcamid = cam
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._rgb, self._depth if depth else None, self._rect, self._context)
        rgb = self._rgb[::-1].copy()      # OpenGL rows run bottom to top
        if not depth:
            return rgb, None
        near = self.model.vis.map.znear * self.model.stat.extent
        far = self.model.vis.map.zfar * self.model.stat.extent
        return rgb, (near * far / (self._depth[::-1] * (far - near) + near)).astype(np.float32)

    def close(self) -> None:
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None


class SimRobot(Robot):
    """The simulated xArm6: motions progress only when the cell steps."""

    def __init__(self, cell: SimCell, limits: Limits | None = None):
        self.cell = cell
        self.limits = limits or Limits()
        m = cell.model
        self._kv_over_kp = np.array([-m.actuator_biasprm[i, 2] / m.actuator_gainprm[i, 0] for i in range(6)])
        self._tendon = m.tendon("grip").id
        cell.add_controller(self)
        self.reset()

    def reset(self) -> None:
        self._q_cmd = self.cell.data.qpos[:6].copy()
        self._segment: dict | None = None
        self._grip: Motion | None = None
        self._grip_since = 0.0

    # -- Robot interface ----------------------------------------------------------------------------------
    def state(self) -> RobotState:
        d = self.cell.data
        site = d.site("tcp")
        return RobotState(time=float(d.time), joints=d.qpos[:6].copy(), position=site.xpos.copy(),
                          orientation=_quat_xyzw(site.xmat), gripper=self._gripper_units(),
                          moving=self._segment is not None)

    def commanded_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The TCP pose the servos are being driven to (where a new trajectory must start)."""
        return kinematics.fk(self._q_cmd)

    def execute(self, trajectory) -> Motion:
        if self._segment is not None:
            raise RobotError("the arm is moving: wait for the motion to finish or stop() it first")
        path = as_path(trajectory)
        check_trajectory(path, self.limits)
        p0, o0 = self.commanded_pose()
        dist = float(np.linalg.norm(path.position[0] - p0))
        angle = float((Rotation.from_quat(path.orientation[0]) * Rotation.from_quat(o0).inv()).magnitude())
        if dist > START_TOLERANCE[0] or angle > START_TOLERANCE[1]:
            raise TrajectoryRefused(f"trajectory starts {dist * 1000:.0f} mm and {np.degrees(angle):.1f} deg from "
                                    f"the current TCP pose (tolerance {START_TOLERANCE[0] * 1000:.0f} mm, "
                                    f"{np.degrees(START_TOLERANCE[1]):.0f} deg); move_to its start first")
        dense = retime(path, self.limits, CONTROL_DT)
        q = check_trajectory(dense, self.limits, kinematics.ik, q_start=self._q_cmd)
        return self._start(dense, q)

    def move_to(self, position, orientation, speed: float | None = None, acc: float | None = None) -> Motion:
        return self.execute(plan_move(self.commanded_pose(), (position, orientation), self.limits, speed, acc,
                                      CONTROL_DT))

    def stop(self) -> None:
        seg = self._segment
        if seg is None or seg.get("stopping"):
            return
        path, tau = seg["path"], self.cell.time - seg["t0"]
        i = int(np.clip(np.searchsorted(path.t, tau), 1, len(path.t) - 1))
        dt = path.t[i] - path.t[i - 1]
        v = (path.position[i] - path.position[i - 1]) / dt
        rots = Rotation.from_quat(path.orientation[[i - 1, i]])
        w = (rots[1] * rots[0].inv()).as_rotvec() / dt
        p, o = kinematics.fk(self._q_cmd)
        brake = stop_path(p, o, v, w, self.limits, CONTROL_DT)
        q = np.empty((len(brake.t), 6))
        q_prev = self._q_cmd
        for k in range(len(brake.t)):
            try:
                q_prev = kinematics.ik(brake.position[k], brake.orientation[k], q_prev)
            except TrajectoryRefused:
                pass  # hold the last solvable target rather than refuse a stop
            q[k] = q_prev
        seg["motion"].status = "stopped"
        if len(brake.t) < 2:  # at rest already (stop_path gives one sample): hold here, nothing to play
            self._q_cmd, self._segment = q[-1], None
            return
        self._start(brake, q)
        self._segment["stopping"] = True

    def _start(self, path: Path, q: np.ndarray) -> Motion:
        motion = Motion(duration=path.duration)
        self._segment = {"path": path, "q": q, "t0": self.cell.time, "motion": motion}
        return motion

    def gripper(self, position: float) -> Motion:
        try:
            value = float(position)
        except (TypeError, ValueError):
            raise RobotError(f"gripper position must be a number 0..850, got {position!r}") from None
        if not 0 <= value <= 850:
            raise RobotError(f"gripper position {value} outside 0..850 (0 closed, 850 open)")
        self.cell.data.ctrl[6] = value / 850 * GRIPPER_OPEN_M
        if self._grip is not None and self._grip.running:
            self._grip.status = "stopped"
        self._grip = Motion()
        self._grip_since = self.cell.time
        return self._grip

    # -- control (called by the cell every period) --------------------------------------------------------
    def control(self, time: float) -> None:
        seg = self._segment
        if seg is not None:
            tau = time + CONTROL_DT - seg["t0"]   # the target for the end of this period
            path, q = seg["path"], seg["q"]
            k = np.searchsorted(path.t, tau)
            if k >= len(path.t):
                self._q_cmd = q[-1]
                qd = np.zeros(6)
                motion = seg["motion"]
                if motion.running:
                    motion.status, motion.progress = "done", 1.0
                self._segment = None
            else:
                k = max(k, 1)
                frac = (tau - path.t[k - 1]) / (path.t[k] - path.t[k - 1])
                self._q_cmd = q[k - 1] + frac * (q[k] - q[k - 1])
                qd = (q[k] - q[k - 1]) / (path.t[k] - path.t[k - 1])
                if seg["motion"].running:
                    seg["motion"].progress = float(tau / max(path.duration, 1e-9))
                    if path.gripper is not None:
                        self.cell.data.ctrl[6] = np.interp(tau, path.t, path.gripper) / 850 * GRIPPER_OPEN_M
                seg["motion"].history.append((time, *self.cell.data.site("tcp").xpos))
            self.cell.data.ctrl[:6] = self._q_cmd + self._kv_over_kp * qd
        self._update_gripper(time)

    def _gripper_units(self) -> float:
        return float(self.cell.data.ten_length[self._tendon] / GRIPPER_OPEN_M * 850)

    def _update_gripper(self, time: float) -> None:
        grip = self._grip
        if grip is None or not grip.running or time - self._grip_since < 0.1:
            return
        target = self.cell.data.ctrl[6] / GRIPPER_OPEN_M * 850
        speed = abs(self.cell.data.qvel[6]) + abs(self.cell.data.qvel[7])
        if abs(self._gripper_units() - target) < 20 or speed < 1e-3:   # reached, or blocked by an object
            grip.status, grip.progress = "done", 1.0
            grip.duration = time - self._grip_since



