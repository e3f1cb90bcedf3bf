"""The MuJoCo xArm6 cell (`SimCell`).

The cell owns the model and data, steps physics in control periods of 10 ms (each period: the robot's
controller sets the servo targets, physics steps, the liquid is updated) and answers the ground-truth
questions an evaluation asks (object poses, drops in the glass and spilled, caps and lid, what the gripper
holds). It also plays the person for the human-helper tasks (`remove_cap`, `put_lid`, ...).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .. import gripper, kinematics
from . import scene
from .liquid import Liquid
from .names import CAPS
from .render import RgbdRenderer

ASSETS = Path(__file__).parent / "assets"
TAG_IDS = (1, 2, 3, 10, 11, 20, 21, 30, 40, 41)   # 40, 41: scene_insert.xml's peg and hole block
TAG_CELL_PIXELS = 16      # texture pixels per marker cell: 6 cells of black square, one white cell round it
CONTROL_DT = 0.01
GRIPPER_OPEN_M = gripper.OPENING_M  # finger opening at gripper.OPEN vendor units
PARKED_CAPS = {"bottle_a_cap": (-0.08, 0.55), "bottle_b_cap": (-0.04, 0.55), "glass_lid": (0.02, 0.55)}
HANDED_OVER = (0.26, 0.58)  # the person's corner of the table (their side, +y), past the parked caps
# where the person stands each object they were given (their corner; anything else at HANDED_OVER)
PERSON_SPOTS = {"bottle_a": (0.10, 0.58), "bottle_b": (0.18, 0.58)}
HANDOVER_SITE = "human"   # the handover pose: where the arm meets the person
HANDOVER_REACH = 0.15     # m: the person reaches a held object this far from the handover pose


def tag_png(tag_id: int) -> bytes:
    """A DICT_4X4_50 marker with a white margin of one cell on each side, as PNG bytes (128 x 128)."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, (dictionary.markerSize + 2) * TAG_CELL_PIXELS)
    m = TAG_CELL_PIXELS
    image = cv2.copyMakeBorder(marker, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
    ok, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    assert ok
    return png.tobytes()


def scene_path(scene_file: str | None = None) -> Path:
    """The file of a scene (a name in drivers/sim/assets or an .xml path; default the full cell);
    FileNotFoundError naming it when there is none."""
    path = Path(scene_file) if scene_file and Path(scene_file).suffix == ".xml" else \
        ASSETS / f"{scene_file or 'scene'}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"scene '{scene_file}': no file {path}")
    return path


def load_model(scene_file: str | None = None) -> mujoco.MjModel:
    """Compile a scene (`scene_path`) with generated tags."""
    path = scene_path(scene_file)
    assets = {f"tag_{i}.png": tag_png(i) for i in TAG_IDS}
    return mujoco.MjModel.from_xml_path(str(path), assets)


def _pose_T(data: mujoco.MjData, body: str) -> np.ndarray:
    """T_base_body of a body (the world frame is the base frame)."""
    T = np.eye(4)
    T[:3, :3] = data.body(body).xmat.reshape(3, 3)
    T[:3, 3] = data.body(body).xpos
    return T


def quat_xyzw(xmat) -> np.ndarray:
    """The quaternion (xyzw) of a MuJoCo frame's rotation matrix. MuJoCo keeps it orthonormal, so scipy's
    re-orthogonalisation is skipped (`assume_valid`: 37 against 108 us a call, the same quaternion)."""
    return Rotation.from_matrix(np.asarray(xmat).reshape(3, 3), assume_valid=True).as_quat()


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
        self.given: set[str] = set()  # objects the person took from the gripper
        scene.apply(self.model, self.data, scene.layout(None if seed is None else np.random.default_rng(seed),
                                                          scene.present(self.model)))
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
            return body.xpos.copy(), quat_xyzw(body.xmat)
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name) >= 0:
            site = self.data.site(name)
            return site.xpos.copy(), quat_xyzw(site.xmat)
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

    def insertion(self, peg: str, block: str) -> tuple[float, float, float]:
        """How far `peg`'s bottom (its body's origin, scene_insert.xml) is below the mouth of `block`'s hole
        (its site "hole"), along the hole's axis (m); how far its axis is from the hole's there (m); and the
        angle between the two axes (deg)."""
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "hole") < 0 or \
                self.model.site_bodyid[self.model.site("hole").id] != self.model.body(block).id:
            raise KeyError(f"'{block}' has no hole (a site named 'hole') in this cell")
        p, q = self.object_pose(peg)
        mouth = self.data.site("hole").xpos
        R = self.data.site("hole").xmat.reshape(3, 3)
        local = R.T @ (p - mouth)
        tilt = float(np.degrees(np.arccos(np.clip(R[:, 2] @ Rotation.from_quat(q).apply([0.0, 0.0, 1.0]), -1, 1))))
        return float(-local[2]), float(np.linalg.norm(local[:2])), tilt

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

    def poured(self, bottle: str) -> int:
        """Drops that left `bottle` since the reset (whatever its fill level)."""
        return self.liquid.initial[bottle] - self.liquid.remaining[bottle]

    def handover_distance(self, name: str) -> float:
        """How far (m) object `name` is from the handover pose."""
        return float(np.linalg.norm(self.object_pose(name)[0] - self.data.site(HANDOVER_SITE).xpos))

    def with_person(self, name: str) -> bool:
        """Whether the person took `name` from the gripper and it still stands in their corner."""
        xy = np.array(PERSON_SPOTS.get(name, HANDED_OVER))
        return name in self.given and float(np.linalg.norm(self.object_pose(name)[0][:2] - xy)) < 0.05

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

    def take(self, name: str, reach: float | None = None) -> None:
        """The person takes `name` out of the gripper and stands it in their corner (a cap that is on stays
        on). Raises ValueError when the gripper does not hold it, or, with `reach` (m), when it is farther
        than that from the handover pose."""
        if self.held() != name:
            raise ValueError(f"the gripper does not hold {name} (it holds {self.held() or 'nothing'})")
        if reach is not None and self.handover_distance(name) > reach:
            raise ValueError(f"{name} is {self.handover_distance(name):.2f} m from the handover pose "
                             f"(the person reaches {reach:.2f} m)")
        body = self.model.body(name)
        rest_z = self.model.qpos0[self.model.jnt_qposadr[body.jntadr[0]] + 2]
        cap = CAPS[name] if name in CAPS and self.is_capped(name) else None
        T_obj_cap = None if cap is None else np.linalg.inv(_pose_T(self.data, name)) @ _pose_T(self.data, cap)
        spot = PERSON_SPOTS.get(name, HANDED_OVER)
        scene.set_pose(self.model, self.data, name, np.array([*spot, rest_z]), Rotation.identity())
        mujoco.mj_forward(self.model, self.data)
        self.given.add(name)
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
        # the robot and the cell refer to each other: left to the cycle collector, closed cells piled up
        # (30 MB more after 30 cells, before a full collection)
        self._controllers.clear()
