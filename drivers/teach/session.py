"""What the teaching page commands: a session of takes (start, stop, keep, discard) on an arm.

`SimTeach`: the MuJoCo cell (any scene, randomised as `eval --randomize` would) stepped in real time by a
thread of its own; the page sets a target pose (dragged in the table plane, raised, lowered and turned by
keys) and the simulated arm goes there by the jerk-limited straight moves every motion takes (`SimRobot.move_to`, checked against the limits; a refused
target leaves the arm where it is and says why), one after the other: a target set while a move runs is
taken when it ends. `FreeDriveTeach`: the real arm in the driver's free drive, the person guiding it by
hand; the page shows its measured joints on the cell's model.

A take samples `robot.sample()` at the demonstration rate (Table 4.2 of the thesis: 50 to 100 Hz) into
`drivers.recorder`'s CSV (`t,x,y,z,qx,qy,qz,qw,gripper`, as `bt-runtime record` writes and
`skills.demos` reads); a kept take is written to `<out>/<skill>_taught_NNN.csv`, the first number free.
Every command and the physics share one lock; rendering holds it only to copy the scene.
"""

from __future__ import annotations

import threading
import time
from dataclasses import astuple
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from .. import gripper
from ..recorder import Recording, write_csv
from ..robot import Limits, RobotError
from .view import FrameRenderer, Orbit

RATE_RANGE = (50.0, 100.0)   # Hz: the thesis' rate_hz (Table 4.2)
STEP_M, TURN_DEG = 0.01, 5.0  # a height key's step and a rotation key's turn
MIN_MOVE = (0.001, np.radians(0.5))  # m, rad: a target nearer than this to the commanded pose is no move
FRAME_PERIOD = 1 / 15         # s between rendered frames
MIN_SAMPLES = 5               # a take shorter than this is no demonstration (skills.demos.MIN_ROWS)


class Refused(Exception):
    """A command refused now (out of turn, a take too short, a file that cannot be written): nothing changed."""


class Teach:
    """A session of takes of `skill` written to `out_dir`; subclasses own the arm and its sampling."""

    robot_kind = ""

    def __init__(self, skill: str, out_dir: str | Path, rate: float):
        self.skill, self.out_dir, self.rate = skill, Path(out_dir), float(rate)
        self.lock = threading.RLock()
        self.phase = "idle"          # idle -> recording (start) -> stopped (stop) -> idle (keep, discard)
        self.recording: Recording | None = None
        self.kept: list[str] = []
        self.message = ""
        self.grip = gripper.OPEN     # the fingers' last command
        self.orbit = Orbit()
        self._renderer = FrameRenderer()
        self._frame: tuple[int, bytes, dict] = (0, b"", {})
        self._frame_ready = threading.Condition()
        self._closing = threading.Event()
        self._threads: list[threading.Thread] = []

    # -- the page's commands --------------------------------------------------------------------------
    def command(self, body: Any) -> dict:
        """Run one command of the page (`{"op": ..., ...}`); the state after it. ValueError: a malformed one;
        Refused or RobotError (the arm's): one refused now, nothing changed."""
        if not isinstance(body, dict) or not isinstance(body.get("op"), str):
            raise ValueError('a command is {"op": NAME, ...}')
        handler = getattr(self, f"op_{body['op']}", None)
        if handler is None:
            ops = ", ".join(sorted(n[3:] for n in dir(self) if n.startswith("op_")))
            raise ValueError(f"unknown op {body['op']!r} (known: {ops})")
        with self.lock:
            self.message = handler(body) or ""
            return self.state()

    def op_start(self, _body) -> str:
        self._phase("idle", "start", "keep or discard the take first")
        self._begin()
        self.recording = Recording(self.robot)
        self.recording.sample()
        self.phase = "recording"
        return f"recording at {self.rate:g} Hz"

    def op_stop(self, _body) -> str:
        self._phase("recording", "stop", "nothing is being recorded")
        self._end()
        self.phase = "stopped"
        return f"stopped: {len(self._take().rows)} samples; keep or discard"

    def op_discard(self, _body) -> str:
        self._phase("stopped", "discard", "stop the take first")
        self.recording, self.phase = None, "idle"
        return "discarded"

    def op_keep(self, _body) -> str:
        self._phase("stopped", "keep", "stop the take first")
        message = self._write(self._take().rows, "taught")
        self.recording, self.phase = None, "idle"
        return message

    def _write(self, rows: list, kind: str) -> str:
        """Write `rows` to `<out>/<skill>_<kind>_NNN.csv`, the first number free; what was written (Refused:
        too short to be a demonstration, or the file cannot be written)."""
        if len(rows) < MIN_SAMPLES:
            raise Refused(f"keep: the take has {len(rows)} samples, a demonstration needs {MIN_SAMPLES}: discard it")
        n = 0
        while (path := self.out_dir / f"{self.skill}_{kind}_{n:03d}.csv").exists():
            n += 1
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            write_csv(path, rows)
        except OSError as exc:
            raise Refused(f"keep: cannot write {path}: {exc.strerror or exc}; the take is kept here") from None
        self.kept.append(str(path))
        return f"kept {path}: {len(rows)} samples, {rows[-1][0]:.2f} s"

    def op_grip(self, body) -> str:
        """Open (`open`: true) or close the fingers, or set them to `position` (0 closed .. 850 open)."""
        value = grip_value(body)
        self.robot.gripper(value)
        self.grip = value
        return ""

    def op_camera(self, body) -> str:
        self.orbit.update(body)
        return ""

    def _take(self) -> Recording:
        """The take recording or stopped (its phase checked before)."""
        if self.recording is None:
            raise RuntimeError(f"no take in phase {self.phase}")
        return self.recording

    def _phase(self, needed: str, op: str, why: str) -> None:
        if self.phase != needed:
            raise Refused(f"{op}: {why} (the take is {self.phase})")

    # -- state and frames -----------------------------------------------------------------------------
    def state(self) -> dict:
        s = self.robot.state()
        rows = self.recording.rows if self.recording else []
        return {"skill": self.skill, "robot": self.robot_kind, "phase": self.phase, "rate": self.rate,
                "samples": len(rows), "seconds": rows[-1][0] if rows else 0.0, "out": str(self.out_dir),
                "kept": list(self.kept), "message": self.message,
                "camera": {"azimuth": self.orbit.azimuth, "elevation": self.orbit.elevation,
                           "distance": self.orbit.distance, "lookat": list(self.orbit.lookat)},
                "tcp": {"position": s.position.tolist(), "orientation": s.orientation.tolist(),
                        "gripper": float(s.gripper)}, "moving": bool(s.moving)}

    def frame(self, after: int = 0, timeout: float = 2.0) -> tuple[int, bytes, dict]:
        """The newest frame (number, JPEG, camera), waiting up to `timeout` s for one newer than `after`."""
        with self._frame_ready:
            self._frame_ready.wait_for(lambda: self._frame[0] > after or self._closing.is_set(), timeout)
            return self._frame

    def _render_loop(self) -> None:
        """A frame every FRAME_PERIOD while what is drawn changes (the arm's and the objects' joints to
        0.1 mrad or 0.1 mm, the camera); none while the cell rests, which leaves the machine to the arm."""
        n, drawn = 0, None
        while not self._closing.wait(FRAME_PERIOD):
            model, data = self._scene()
            with self.lock:
                key = (np.round(data.qpos, 4).tobytes(), astuple(self.orbit))
            if key == drawn:
                continue
            drawn = key
            jpeg, camera = self._renderer.render(model, data, self.orbit, self.lock)
            n += 1
            with self._frame_ready:
                self._frame = (n, jpeg, camera)
                self._frame_ready.notify_all()
        self._renderer.close()   # in the thread whose GL context it is

    def _spawn(self, target, name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def run(self) -> Teach:
        """Start the session's threads (rendering, and the subclass's)."""
        self._spawn(self._render_loop, "teach-render")
        return self

    def close(self) -> None:
        self._closing.set()
        with self._frame_ready:
            self._frame_ready.notify_all()
        for thread in self._threads:
            thread.join(timeout=5)
        with self.lock:
            if self.phase == "recording":
                self._end()
                self.phase = "stopped"

    # -- what a subclass provides ---------------------------------------------------------------------
    robot: Any

    def _begin(self) -> None:
        """The take starts (on the real arm: free drive on)."""

    def _end(self) -> None:
        """The take ends (on the real arm: free drive off)."""

    def _scene(self) -> tuple[Any, Any]:
        """The MjModel and MjData to draw (the data read under `lock`)."""
        raise NotImplementedError


class Jogged:
    """The simulated arm sent to the page's target: dragged in the table plane, raised, lowered and turned by
    keys, each target reached by a jerk-limited straight move (`_follow`, called each control period or
    tick by the owner of the cell). Needs `robot` (a SimRobot), `cell` (its SimCell), `grip` and `message`."""

    robot: Any
    cell: Any
    grip: float
    message: str
    target_position: np.ndarray
    target_rotation: Rotation

    def _aim_here(self) -> None:
        position, orientation = self.robot.commanded_pose()
        self.target_position, self.target_rotation = np.asarray(position, float), Rotation.from_quat(orientation)

    def _follow(self) -> None:
        """At rest and away from the target: start the jerk-limited move there (a refusal is reported and
        the target set back to where the arm is)."""
        if self.robot.state().moving:
            return
        position, rotation = self.target_position, self.target_rotation
        here, quat = self.robot.commanded_pose()
        gap = float(np.linalg.norm(position - here))
        turn = float((rotation * Rotation.from_quat(quat).inv()).magnitude())
        if gap < MIN_MOVE[0] and turn < MIN_MOVE[1]:
            return
        try:
            self.robot.move_to(position, rotation.as_quat())
        except RobotError as exc:
            self.message = f"the arm refused the move: {exc}"
            self._aim_here()

    def op_drag(self, body) -> str:
        """Move the target to `x`, `y` (m, base frame) at its height, within the workspace."""
        x, y = (_number(body, k) for k in ("x", "y"))
        self._set_position(np.array([x, y, self.target_position[2]]))
        return ""

    def op_height(self, body) -> str:
        """Raise (`steps` > 0) or lower the target by `steps` (any fraction) key steps of STEP_M."""
        self._set_position(self.target_position + [0.0, 0.0, STEP_M * _number(body, "steps")])
        return ""

    def op_turn(self, body) -> str:
        """Turn the target about the vertical by `steps` key steps of TURN_DEG (positive: counter-clockwise
        seen from above)."""
        turn = Rotation.from_euler("z", TURN_DEG * _number(body, "steps"), degrees=True)
        self.target_rotation = turn * self.target_rotation
        return ""

    def _set_position(self, position) -> None:
        lo, hi = np.asarray(self.robot.limits.workspace_min), np.asarray(self.robot.limits.workspace_max)
        self.target_position = np.clip(np.asarray(position, float), lo, hi)

    def jog_state(self) -> dict:
        """The target, the workspace, what the fingers hold and the objects' poses, for `state`."""
        position, rotation = self.target_position, self.target_rotation
        down = rotation * Rotation.from_euler("x", 180, degrees=True).inv()
        return {"held": self.cell.held(),
                "target": {"position": position.tolist(), "orientation": rotation.as_quat().tolist(),
                           "yaw_deg": float(np.degrees(down.as_rotvec()[2])), "gripper": self.grip},
                "workspace": [list(self.robot.limits.workspace_min), list(self.robot.limits.workspace_max)],
                # what the picture shows, for page drivers that aim by numbers (a person aims by eye)
                "objects": {name: _pose(self.cell.object_pose(name)) for name in _objects(self.cell)}}


class SimTeach(Jogged, Teach):
    """Teaching the simulated arm: the cell stepped in real time, the arm sent to the page's target."""

    robot_kind = "sim"

    def __init__(self, skill: str, out_dir, rate: float = 100.0, limits: Limits | None = None, seed: int = 0,
                 scene: str | None = None, randomize: str | None = None):
        from ..sim import CONTROL_DT
        from ..sim.randomize import spec

        steps = 1.0 / rate / CONTROL_DT
        if not (RATE_RANGE[0] <= rate <= RATE_RANGE[1] and abs(steps - round(steps)) < 1e-9):
            raise ValueError(f"rate {rate:g} Hz: in simulation the demonstration rate is 50 or 100 Hz (the "
                             f"thesis' {RATE_RANGE[0]:g} to {RATE_RANGE[1]:g} Hz, whole periods of the "
                             f"{1 / CONTROL_DT:g} Hz control)")
        self.dt, self._every, self._steps = CONTROL_DT, round(steps), 0
        self.scene, self.level, self.limits = scene, spec(randomize), limits
        self.seed = seed
        self.cell, self.robot = self._build(seed)
        super().__init__(skill, out_dir, rate)
        self._aim_here()

    def _build(self, seed: int):
        """A fresh cell (its objects placed by `seed`, randomised as `eval --randomize` would for that trial
        seed) and its arm at home."""
        from ..sim import SimCell, SimRobot, randomize

        cell = SimCell(self.scene, seed=seed)
        randomize.apply(cell, randomize.draw(self.level, seed))
        return cell, SimRobot(cell, self.limits)

    def run(self) -> SimTeach:
        super().run()
        self._spawn(self._physics_loop, "teach-physics")
        return self

    def _physics_loop(self) -> None:
        """Step the cell every control period, paced to wall time; sample the take every `_every` steps.
        Sample times are the simulation's: a late step delays the take, never changes its rate."""
        next_t = time.monotonic()
        while not self._closing.is_set():
            with self.lock:
                self._follow()
                self.cell.step(self.dt)
                if self.phase == "recording":
                    self._steps += 1
                    if self._steps % self._every == 0:
                        self._take().sample()
            next_t += self.dt
            lag = next_t - time.monotonic()
            if lag > 0:
                time.sleep(lag)
            elif lag < -0.5:   # far behind (a loaded machine): go on from now rather than race
                next_t = time.monotonic()

    def _begin(self) -> None:
        self._steps = 0   # control periods since the take's first sample

    def op_scene(self, body) -> str:
        """A fresh cell (objects placed by `seed`, default the next one), the arm at home; not while recording."""
        if self.phase == "recording":
            raise Refused("scene: stop the take first")
        seed = int(_number(body, "seed")) if "seed" in body else self.seed + 1
        old, (self.cell, self.robot), self.seed = self.cell, self._build(seed), seed
        old.close()
        self._aim_here()
        self.grip = gripper.OPEN
        return f"new scene (seed {self.seed})"

    def state(self) -> dict:
        state = super().state()
        state.update(seed=self.seed, **self.jog_state())
        return state

    def _scene(self):
        cell = self.cell   # once: New scene may swap it meanwhile
        return cell.model, cell.data

    def close(self) -> None:
        super().close()
        self.cell.close()


class FreeDriveTeach(Teach):
    """Teaching the real arm in its driver's free drive; the page draws the measured joints on the cell's
    model (its objects are the model's, not the real ones)."""

    robot_kind = "xarm"

    def __init__(self, skill: str, out_dir, connect, rate: float = 100.0):
        """`connect()` returns the arm's driver; `run` calls it once the page's renderer is up, so that
        compiling the model and making the GL context (the process busy for a while) come before the
        driver watches the arm's reports: a stall then would read as a lost link."""
        from ..sim import SimCell

        if not RATE_RANGE[0] <= rate <= RATE_RANGE[1]:
            raise ValueError(f"rate {rate:g} Hz: the demonstration rate is {RATE_RANGE[0]:g} to {RATE_RANGE[1]:g} Hz "
                             "(the thesis' Table 4.2)")
        self.twin = SimCell()
        self._connect = connect
        self.robot = None
        self._sampling = threading.Event()
        super().__init__(skill, out_dir, rate)

    def run(self) -> FreeDriveTeach:
        super().run()
        self.frame(0, timeout=60)
        robot = self._connect()
        if not callable(getattr(robot, "free_drive", None)):
            raise RobotError(f"{type(robot).__name__} has no free drive: the real arm cannot be taught by hand here")
        with self.lock:
            self.robot = robot
        self._spawn(self._sample_loop, "teach-sampler")
        return self

    def _sample_loop(self) -> None:
        """While a take records, a fresh measurement every 1 / rate s of wall time."""
        period = 1.0 / self.rate
        next_t = time.monotonic()
        while not self._closing.is_set():
            if self._sampling.is_set():
                with self.lock:
                    if self.phase == "recording":
                        self._take().sample()
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _begin(self) -> None:
        self.robot.free_drive(True)
        self._sampling.set()

    def _end(self) -> None:
        self._sampling.clear()
        self.robot.free_drive(False)

    def op_drag(self, _body) -> str:
        raise Refused("the real arm is guided by hand in free drive (start a take), not dragged on the page")

    op_height = op_turn = op_scene = op_drag

    def _scene(self):
        return joints_scene(self.twin, self.robot)


def joints_scene(twin, robot) -> tuple[Any, Any]:
    """The MjModel and MjData of the cell `twin` (a SimCell) with the arm and fingers where `robot` measures
    them (the real arm drawn on the cell's model); `robot` None (not connected yet): the model as it is."""
    import mujoco

    if robot is None:
        return twin.model, twin.data
    data, s = twin.data, robot.state()
    data.qpos[:6] = s.joints
    data.qpos[6:8] = gripper.to_metres(s.gripper) / 2
    mujoco.mj_kinematics(twin.model, data)
    return twin.model, data


def grip_value(body: dict) -> float:
    """The fingers' command of a `grip` op: `position` (0 closed .. 850 open), else open or closed."""
    return _number(body, "position") if "position" in body else gripper.OPEN if body.get("open") else gripper.CLOSED


def _number(body: dict, key: str) -> float:
    value = body.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ValueError(f"{body.get('op')}: {key} must be a finite number, got {value!r}")
    return float(value)


def _objects(cell) -> list[str]:
    """The names of the bodies on the table of any scene: those hung from the world but the arm and the
    liquid's drops."""
    model = cell.model
    arm = model.body_rootid[model.site("tcp").bodyid[0]]
    skip = {0, int(arm), *cell.liquid.drops}
    return [model.body(i).name for i in range(model.nbody) if model.body_parentid[i] == 0 and i not in skip]


def _pose(pose) -> dict:
    position, orientation = pose
    return {"position": [float(v) for v in position], "orientation": [float(v) for v in orientation]}
