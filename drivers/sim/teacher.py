"""A scripted demonstrator for the MuJoCo cell: moves the arm the way a person guiding it would.

Each demonstration is a list of steps (TCP paths and gripper commands). Paths are minimum-jerk segments
whose durations vary by about 20%, with occasional hesitations (short pauses mid-way), rest at the start
and end, and about 1 mm of tremor (low-passed noise below 3 Hz, so it stays within the acceleration
limits; faded in and out at each path's ends, so that a path starts where the arm is). The teacher knows the true object poses (it is the person); the pose variation comes from the
cell's seeded layout. Skills: pick (a cube, from above), pick_side (a bottle or the lidded glass from the
side, from the `high` pose: down onto it along the approach, as PICK_STRAIGHT takes it), pick_side_glass (the
same, always the lidded glass), place (a held cube into the basket, from where the cube trees let go of
it: PLACE_FROM), pour (a held, uncapped bottle over the glass, pivoting about the spout), shake
(the lidded glass, 2 to 2.6 Hz, peak acceleration 73% of the robot's limit), insert (a held peg turned
square to the hole block's hole and put straight down into it, in scene_insert.xml: INSERT_FROM).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation, Slerp

from bt_runtime.core.poses import side_grasp

from .. import gripper
from ..execution import TcpTrajectory
from .scene import ATTACHED, set_pose

DT = 0.01
TREMOR_FADE_S = 0.2   # the tremor fades in and out over this long at a path's ends
DOWN = Rotation.from_quat([1.0, 0, 0, 0])                           # TCP z pointing down
SKILLS = ("pick", "pick_side", "pick_side_glass", "place", "pour", "shake", "insert")
SCENES = {"insert": "scene_insert"}   # the skills shown in a scene variant (drivers/sim/assets), by its name
CUBES = ("red_cube", "green_cube", "blue_cube")
# pick_side: what it takes, at the grasp height LocateObject gives a standing object (half its height plus
# the glossary's grasp offset), from the trees' approach (yaw, as PICK_STRAIGHT's default) and start pose
SIDE_GRASPS = {"bottle_a": 0.09, "bottle_b": 0.09, "glass": 0.06}
SIDE_APPROACH = np.radians(105)
HIGH = np.array([0.40, 0.0, 0.32])                 # trees/common.yaml's pose `high`, tool down
# place: the cube is let go PLACE_DROP over the basket's floor, at a spot up to PLACE_JITTER (x, y) off its
# middle (the open fingers, 85 mm across y, keep 1 cm from its walls, 145 mm apart inside: at 3 cm off, a
# finger caught the wall going back up); the place starts PLACE_FROM from there, over the table at about
# `high`'s height (trees/checks.yaml's PICK_PLACE_CHECKED carries the cube there: `approach`)
PLACE_DROP = 0.06
PLACE_JITTER = np.array([0.03, 0.015])
PLACE_FROM = np.array([-0.05, -0.15, 0.26])
# insert: the peg is taken by its head (PEG_HEAD over its base) and let go with its shaft down in the hole,
# the TCP then PEG_IN over the hole's mouth; the insert starts INSERT_FROM from there (trees/insert_peg.yaml
# carries the peg there: `relative_start`), comes over the hole INSERT_OVER above, and goes straight down
PEG_HEAD = 0.07
PEG_IN = 0.04
INSERT_FROM = np.array([0.06, 0.08, 0.16])
INSERT_OVER = 0.06
ASIDE = np.array([0.20, 0.0])    # where the recipe (trees/mixture.yaml) puts bottle_a before it takes bottle_b
PEAK_SPEED, PEAK_ACC = 0.22, 1.0                   # m/s, m/s^2: a person guiding the arm, inside Limits
PEAK_ANGULAR_SPEED, PEAK_ANGULAR_ACC = 1.2, 4.0    # rad/s, rad/s^2
SHAKE_ACC = 0.73                                   # shake peak acceleration / Limits.max_tcp_acc


def min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


class Teacher:
    """Builds demonstrations from the current cell state; `rng` sets the human variation."""

    def __init__(self, cell, rng: np.random.Generator):
        self.cell, self.rng = cell, rng

    # -- building blocks ----------------------------------------------------------------------------------
    def _duration(self, nominal: float) -> float:
        return nominal * self.rng.uniform(0.8, 1.2)

    def segment(self, start, goal, nominal: float, hesitate: bool = False) -> list[tuple[np.ndarray, Rotation]]:
        """Poses every DT from `start` to `goal` ((position, Rotation) pairs), minimum jerk."""
        if hesitate and self.rng.random() < 0.5:   # stop part-way and go on, as a person re-aiming would
            f = self.rng.uniform(0.4, 0.7)
            mid = (start[0] + f * (goal[0] - start[0]), Slerp([0, 1], Rotation.concatenate([start[1], goal[1]]))(f))
            return (self.segment(start, mid, nominal * f) + self.rest(mid, self.rng.uniform(0.2, 0.5))
                    + self.segment(mid, goal, nominal * (1 - f)))
        length = float(np.linalg.norm(goal[0] - start[0]))
        angle = float((goal[1] * start[1].inv()).magnitude())
        # Minimum jerk peaks at 1.875 d/T in speed and 5.77 d/T^2 in acceleration: keep well inside the limits.
        shortest = max(1.875 * length / PEAK_SPEED, np.sqrt(5.77 * length / PEAK_ACC),
                       1.875 * angle / PEAK_ANGULAR_SPEED, np.sqrt(5.77 * angle / PEAK_ANGULAR_ACC))
        n = max(2, int(round(max(self._duration(nominal), shortest * self.rng.uniform(1.0, 1.2)) / DT)))
        s = min_jerk(np.linspace(0, 1, n))
        slerp = Slerp([0, 1], Rotation.concatenate([start[1], goal[1]]))
        return [(start[0] + si * (goal[0] - start[0]), slerp(si)) for si in s]

    def rest(self, pose, seconds: float):
        return [pose] * int(round(seconds * self.rng.uniform(0.8, 1.2) / DT))

    def to_path(self, poses) -> TcpTrajectory:
        """Poses every DT with tremor (about 1 mm, below 3 Hz) added to the position, faded in and out over
        TREMOR_FADE_S: each path starts on its first pose, where the one before ended, as the drivers' start
        tolerance (2 mm) demands; at full strength at both ends, the tremor of two paths put about one join in
        fifteen more than 2 mm apart (2000 draws of it)."""
        p = np.array([x[0] for x in poses])
        noise = sosfiltfilt(butter(2, 3.0, fs=1 / DT, output="sos"), self.rng.normal(size=(len(p) + 200, 3)), axis=0)
        noise = noise[100:-100] / (noise.std() + 1e-12) * 0.001 / np.sqrt(3)
        t = DT * np.arange(len(p))
        fade = min_jerk(np.clip(np.minimum(t, t[-1] - t) / TREMOR_FADE_S, 0, 1))
        return TcpTrajectory(t, p + fade[:, None] * noise, Rotation.concatenate([x[1] for x in poses]).as_quat())

    # -- skills: each returns (setup steps, demonstrated steps) -------------------------------------------
    def demo(self, skill: str, robot) -> tuple[list, list]:
        return getattr(self, f"_{skill}")(robot)

    def _here(self, robot):
        p, q = robot.commanded_pose()
        return np.asarray(p), Rotation.from_quat(q)

    def _pick_steps(self, robot, cube: str, rest_first: bool = True, height: float = 0.0):
        """Steps taking `cube` (or the peg, grasped `height` over its body's origin) from above and lifting it."""
        c = self.cell.object_pose(cube)[0] + [0, 0, height]
        yaw = Rotation.from_quat(self.cell.object_pose(cube)[1]).as_euler("xyz")[2]
        yaw = (yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4            # the nearest face pair to the fingers
        grasp_R = Rotation.from_euler("z", yaw) * DOWN
        above = (c + [0, 0, self.rng.uniform(0.08, 0.12)], grasp_R)
        at = (c + [0, 0, 0.002], grasp_R)
        here = self._here(robot)
        approach = self.rest(here, 0.6) if rest_first else []
        approach += self.segment(here, above, 2.0, hesitate=True) + self.segment(above, at, 1.2)
        approach += self.rest(at, 0.3)
        lift_to = (at[0] + [0, 0, self.rng.uniform(0.10, 0.14)], grasp_R)
        lift = self.segment(at, lift_to, 1.2) + self.rest(lift_to, 0.6)
        return [("move", self.to_path(approach)), ("grip", 0), ("move", self.to_path(lift))]

    def _pick(self, robot):
        return [], self._pick_steps(robot, CUBES[self.rng.integers(len(CUBES))])

    def _pick_side(self, robot):
        # each in turn by the scene's seed (the generator's first draws for small seeds are mostly alike)
        return self._side_pick_of(robot, tuple(SIDE_GRASPS)[(self.cell.seed or 0) % len(SIDE_GRASPS)])

    def _pick_side_glass(self, robot):
        return self._side_pick_of(robot, "glass")

    def _side_pick_of(self, robot, body: str):
        if body == "bottle_b":   # the wrist comes down over bottle_a's place
            for part, z in (("bottle_a", 0.0), ("bottle_a_cap", ATTACHED["bottle_a_cap"][1])):
                set_pose(self.cell.model, self.cell.data, part, np.array([*ASIDE, z]), Rotation.identity())
            mujoco.mj_forward(self.cell.model, self.cell.data)
        setup = [("move", self.to_path(self.segment(self._here(robot), (HIGH, DOWN), 1.5)))]
        return setup, [("plan", lambda r: self._pick_side_steps(r, body))]

    def _pick_side_steps(self, robot, body: str):
        """From `high`: over the grasp (the tool already turned to the side), straight down onto it with the
        fingers astride, close, lift."""
        b = self.cell.object_pose(body)[0]
        t = np.array([np.cos(SIDE_APPROACH), np.sin(SIDE_APPROACH), 0.0])
        R = side_grasp(t)
        at = (np.array([b[0], b[1], SIDE_GRASPS[body]]), R)
        over = (at[0] + [0, 0, self.rng.uniform(0.17, 0.21)], R)
        here = self._here(robot)
        approach = (self.rest(here, 0.6) + self.segment(here, over, 2.0, hesitate=True) + self.segment(over, at, 1.6)
                    + self.rest(at, 0.3))
        lift_to = (at[0] + [0, 0, self.rng.uniform(0.11, 0.14)], R)
        lift = self.segment(at, lift_to, 1.2) + self.rest(lift_to, 0.6)
        return [("move", self.to_path(approach)), ("grip", 0), ("move", self.to_path(lift))]

    def _place(self, robot):
        """Picks a cube, carries it over the table at `high` (tool down) and on to PLACE_FROM from where it
        will be let go, as the cube trees do (trees/checks.yaml's PICK_PLACE_CHECKED). Into the basket
        only: every learner re-targets the place to another spot by a translation (the motion from its
        start to the release is the same), and demonstrations into two targets make two clusters of
        positions, whose mean GMM-GMR's regression wavers between."""
        setup = self._pick_steps(robot, CUBES[self.rng.integers(len(CUBES))], rest_first=False)
        lifted = setup[-1][1]
        carry_from = (lifted.position[-1], Rotation.from_quat(lifted.orientation[-1]))
        spot = self.cell.object_pose("basket")[0] + [*self.rng.uniform(-1, 1, 2) * PLACE_JITTER, 0]
        at = spot + [0, 0, PLACE_DROP]
        start = (at + PLACE_FROM + self.rng.uniform(-0.01, 0.01, 3), DOWN)
        setup += [("move", self.to_path(self.segment(carry_from, (HIGH, DOWN), 2.0))),
                  ("move", self.to_path(self.segment((HIGH, DOWN), start, 1.5)))]
        return setup, [("plan", lambda r: self._place_steps(r, at))]

    def _place_steps(self, robot, at: np.ndarray):
        """Over the spot at the start's height, straight down to where the cube is let go (`at`), open,
        back up 9 cm."""
        here = self._here(robot)
        over = (np.array([at[0], at[1], here[0][2]]), here[1])
        release = (at, here[1])
        above = (at + [0, 0, 0.09], here[1])
        move = (self.rest(here, 0.6) + self.segment(here, over, 2.2, hesitate=True)
                + self.segment(over, release, 1.5))
        back = self.rest(release, 0.3) + self.segment(release, above, 1.0) + self.rest(above, 0.6)
        return [("move", self.to_path(move + self.rest(release, 0.2))), ("grip", gripper.OPEN),
                ("move", self.to_path(back))]

    def _insert(self, robot):
        """Picks the peg, carries it by `high` to INSERT_FROM off the hole, from where it is put in."""
        setup = self._pick_steps(robot, "peg", rest_first=False, height=PEG_HEAD)
        lifted = setup[-1][1]
        carry_from = (lifted.position[-1], Rotation.from_quat(lifted.orientation[-1]))
        at = self.cell.data.site("hole").xpos + [0, 0, PEG_IN]
        start = (at + INSERT_FROM + self.rng.uniform(-0.01, 0.01, 3), carry_from[1])
        setup += [("move", self.to_path(self.segment(carry_from, (HIGH, carry_from[1]), 2.0))),
                  ("move", self.to_path(self.segment((HIGH, carry_from[1]), start, 1.5)))]
        return setup, [("plan", lambda r: self._insert_steps(r, at))]

    def _insert_steps(self, robot, at: np.ndarray):
        """Over the hole, the peg square to it (the block's yaw, of the four its square allows the nearest),
        slowly straight down into the hole to `at`, a pause, open, back up 9 cm."""
        here = self._here(robot)
        block_yaw = Rotation.from_quat(self.cell.object_pose("hole_block")[1]).as_euler("xyz")[2]
        held_yaw = (here[1] * DOWN.inv()).as_euler("xyz")[2]
        yaw = block_yaw + np.pi / 2 * np.round((held_yaw - block_yaw) / (np.pi / 2))
        R = Rotation.from_euler("z", yaw) * DOWN
        over = (at + [0, 0, INSERT_OVER], R)
        release = (at, R)
        above = (at + [0, 0, 0.09], R)
        move = (self.rest(here, 0.6) + self.segment(here, over, 2.2, hesitate=True) + self.rest(over, 0.3)
                + self.segment(over, release, 2.5))
        back = self.rest(release, 0.3) + self.segment(release, above, 1.0) + self.rest(above, 0.6)
        return [("move", self.to_path(move + self.rest(release, 0.3))), ("grip", gripper.OPEN),
                ("move", self.to_path(back))]

    def _grasp_side(self, robot, body: str, height: float, lift: float, turn: float = 0.0):
        """Steps grasping `body` from the side at `height` and lifting it by `lift`.

        The approach is tangential (perpendicular to the radial direction from the base): the tool then
        stands 90 deg from the forearm, far from the wrist singularity (joint 5 at zero), and turning the
        grasped object about the approach axis is mostly a joint-6 rotation. `turn` (rad) swings the
        approach outward, so that the wrist and the stand-off pose come nearer the base (far objects
        otherwise stretch the elbow)."""
        b = self.cell.object_pose(body)[0]
        r = np.array([b[0], b[1], 0.0]) / np.linalg.norm(b[:2])
        t = np.cos(turn) * np.cross([0, 0, 1.0], r) + np.sin(turn) * r
        R = side_grasp(t)
        at = (np.array([b[0], b[1], height]), R)
        pre = (at[0] - 0.12 * t, R)
        here = self._here(robot)
        up = (at[0] + [0, 0, lift], R)
        approach = self.segment(here, (pre[0] + [0, 0, 0.05], R), 2.0) + self.segment((pre[0] + [0, 0, 0.05], R), pre, 0.8)
        return [("move", self.to_path(approach + self.segment(pre, at, 1.2) + self.rest(at, 0.2))),
                ("grip", 0), ("move", self.to_path(self.segment(at, up, 1.2)))]

    def _pour(self, robot):
        self.cell.remove_cap("bottle_a")
        self.cell.remove_cap("glass")
        return self._grasp_side(robot, "bottle_a", 0.09, 0.14), [("plan", self._pour_plan)]

    def _pour_plan(self, robot):
        here = self._here(robot)
        spout = self.cell.data.site("bottle_a_spout").xpos.copy()
        offset = here[1].inv().apply(spout - here[0])                 # spout in the TCP frame
        glass = self.cell.object_pose("glass")[0]
        lead = here[1].apply([0, 1.0, 0])                 # tcp y: where the spout points once tipped
        target = glass - 0.012 * lead / np.linalg.norm(lead) + [0, 0, self.rng.uniform(0.13, 0.15)]
        raised = np.array([0, 0, 0.22])   # upright, the bottle's bottom clears the rim; it descends as it tips
        tilt = np.radians(self.rng.uniform(105, 120))
        axis = here[1].apply([0, 0, 1.0])          # the approach direction: turning about it tips the bottle

        def pivot(s):          # TCP pose with the bottle turned by s * tilt about the approach axis at the spout
            R = Rotation.from_rotvec(s * tilt * axis) * here[1]
            return target + (1 - s ** 2) * raised - R.apply(offset), R   # descend late, once the bottom swung clear

        over = pivot(0.0)

        n = int(round(max(self._duration(2.2), np.sqrt(5.77 * tilt / PEAK_ANGULAR_ACC)) / DT))
        tip = [pivot(s) for s in min_jerk(np.linspace(0, 1, n))]
        hold = self.rest(tip[-1], 1.5)
        back = tip[::-1]
        poses = (self.rest(here, 0.6) + self.segment(here, over, 2.2, hesitate=True) + tip + hold + back
                 + self.rest(over, 0.6))
        return [("move", self.to_path(poses))]

    def _shake(self, robot):
        return self._grasp_side(robot, "glass", 0.06, 0.12, turn=np.radians(15)), [("plan", self._shake_plan)]

    def _shake_plan(self, robot):
        here = self._here(robot)
        inward = -np.array([here[0][0], here[0][1], 0.0]) / np.linalg.norm(here[0][:2])
        centre = (here[0] + [0, 0, 0.05] + 0.05 * inward, here[1])   # up and in: clear of the stretched elbow
        freq = self.rng.uniform(2.0, 2.6)
        # Peak acceleration SHAKE_ACC of the limit: the tremor and the ramps in and out stay under it.
        amp = SHAKE_ACC * robot.limits.max_tcp_acc / (2 * np.pi * freq) ** 2
        seconds = self.rng.uniform(2.0, 3.0)
        t = np.arange(0, seconds, DT)
        envelope = min_jerk(np.clip(np.minimum(t, seconds - t) / 0.6, 0, 1))
        axis = np.array([0, 1.0, 0.3]) / np.linalg.norm([0, 1.0, 0.3])
        shake = [(centre[0] + a * axis, centre[1]) for a in amp * envelope * np.sin(2 * np.pi * freq * t)]
        poses = self.rest(here, 0.6) + self.segment(here, centre, 1.0) + shake + self.rest(centre, 0.6)
        return [("move", self.to_path(poses))]


def run_steps(robot, cell, steps, sample: Callable[[], None] | None, period: float) -> None:
    """Execute steps, stepping the cell by `period` and calling `sample()` after each step of time."""
    for step in steps:
        if step[0] == "plan":
            run_steps(robot, cell, step[1](robot), sample, period)
            continue
        motion = robot.execute(step[1]) if step[0] == "move" else robot.gripper(step[1])
        while motion.running:
            cell.step(period)
            if sample:
                sample()
        if motion.status != "done":
            raise RuntimeError(f"teacher step {step[0]} ended {motion.status}: {motion.error}")
