"""The level in the glass read from a MuJoCo depth image of the real cell model (perception/liquid.py)."""

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers.sim.cell import SimCell
from drivers.sim.liquid import ML_PER_DROP
from perception.frames import make_T
from perception.glossary import GlossaryError, load_glossary, parse_glossary
from perception.liquid import read_level, read_spill
from perception.mujoco_camera import MujocoCamera
from perception.service import VisionError

GLASS = load_glossary().get("glass")


@pytest.fixture(scope="module")
def cell():
    cell = SimCell()
    lid = cell.model.equality("glass_lid").id
    cell.data.eq_active[lid] = 0
    adr = cell.model.jnt_qposadr[cell.model.body_jntadr[cell.model.body("glass_lid").id]]
    cell.data.qpos[adr:adr + 3] = [0.9, 0.9, 0.004]   # the lid off the glass, out of the way
    mujoco.mj_forward(cell.model, cell.data)
    return cell


def _look(cell, in_glass: int, over=(0.0, 0.0), height=0.32, spilt=()) -> tuple:
    """A frame from a camera looking straight down, `height` over the glass's rim (LOOK_INTO_GLASS's),
    moved `over` (x, y) from its axis; the glass holding `in_glass` drops, `spilt` ((dx, dy) from the glass's
    axis, drops) on the table."""
    cell.liquid.reset()
    for at, drops in spilt:
        cell.liquid.spill(cell.data.xpos[cell.model.body("glass").id][:2] + at, drops)
    cell.liquid.in_glass = in_glass
    cell.liquid._show_level()
    glass = cell.data.xpos[cell.model.body("glass").id].copy()
    cam = cell.model.camera("scene_cam").id
    cell.model.cam_pos[cam] = glass + [over[0], over[1], GLASS.height + height]
    cell.model.cam_quat[cam] = [1, 0, 0, 0]   # MuJoCo's camera looks along its -z: down
    mujoco.mj_forward(cell.model, cell.data)
    camera = MujocoCamera(cell.model, cell.data, "scene_cam", 640, 480)
    try:
        return camera.read(), glass
    finally:
        camera.close()


@pytest.mark.parametrize("drops", [0, 5, 13, 20, 33])
@pytest.mark.parametrize("over", [(0.0, 0.0), (0.07, 0.0)])   # on the axis; 7 cm off it, like the wrist camera
def test_the_level_read_is_what_the_glass_holds(cell, drops, over):
    frame, glass = _look(cell, drops, over)
    reading = read_level(frame, glass, GLASS)
    assert reading.quantity == pytest.approx(drops * ML_PER_DROP, abs=0.3 * ML_PER_DROP)   # mL
    assert reading.table_z == pytest.approx(0.0, abs=0.001)


def test_a_camera_pose_error_cancels_against_the_table_seen_round_the_glass(cell):
    """A hand-eye error of 8 mm along the optical axis and 1.5 deg: the table is seen 8 mm off, the level is
    not (within a quarter of a drop)."""
    frame, glass = _look(cell, 20)
    error = make_T([0.004, -0.003, 0.008], Rotation.from_euler("xy", [1.5, -1.0], degrees=True).as_matrix())
    believed = dataclasses.replace(frame, T_base_cam=frame.T_base_cam @ error)
    reading = read_level(believed, glass, GLASS)
    assert abs(reading.table_z) > 0.006
    assert reading.quantity == pytest.approx(20 * ML_PER_DROP, abs=0.25 * ML_PER_DROP)


def test_a_lidded_glass_is_not_read_as_full(cell):
    frame, glass = _look(cell, 0)
    lid_on = frame.depth.copy()
    centre = np.array(frame.depth.shape) // 2
    lid_on[centre[0] - 60:centre[0] + 60, centre[1] - 60:centre[1] + 60] -= GLASS.height   # a cover at the rim
    with pytest.raises(VisionError, match="covered"):
        read_level(dataclasses.replace(frame, depth=lid_on), glass, GLASS)


def test_a_glass_out_of_view_or_without_depth_is_refused_with_the_reason(cell):
    frame, glass = _look(cell, 10)
    with pytest.raises(VisionError, match="not in view"):
        read_level(frame, glass + [0.5, 0.0, 0.0], GLASS)
    with pytest.raises(VisionError, match="no depth image"):
        read_level(dataclasses.replace(frame, depth=None), glass, GLASS)
    with pytest.raises(VisionError, match="no 'liquid' entry"):
        read_level(frame, glass, load_glossary().get("bottle_a"))


SPILLS = {"none": (), "a drop 7 cm off": [((0.07, 0.02), 1)],
          "two puddles": [((0.07, 0.02), 1), ((0.08, 0.04), 1), ((-0.05, -0.08), 2)],
          "against the glass": [((0.045, 0.0), 3)], "a large one": [((0.1, 0.0), 12)]}


@pytest.mark.parametrize("spilt", SPILLS.values(), ids=SPILLS.keys())
def test_the_spill_read_is_what_lies_on_the_table(cell, spilt):
    frame, glass = _look(cell, 15, spilt=spilt)
    reading = read_spill(frame, glass, GLASS)
    truth = cell.liquid.on_table * ML_PER_DROP
    assert truth == sum(drops for _, drops in spilt) * ML_PER_DROP
    # within a tenth (the puddle against the glass is partly hidden by its wall: docs/perception.md)
    assert reading.quantity == pytest.approx(truth, rel=0.1, abs=0.05 * ML_PER_DROP)
    assert len(reading.patches) == len(cell.liquid.puddles)
    assert reading.seen > 0.7
    assert read_level(frame, glass, GLASS).quantity == pytest.approx(15 * ML_PER_DROP, abs=0.3 * ML_PER_DROP)


def test_what_has_the_liquids_colour_but_stands_on_the_table_is_not_a_spill(cell):
    """The blue cube is nearly the liquid's hue; here everything standing 3 cm or more over the table (the
    bottles, the basket's walls) is painted the liquid's colour: only a puddle's height is liquid."""
    frame, glass = _look(cell, 15, spilt=[((-0.07, 0.0), 1)])
    painted = frame.rgb.copy()
    painted[frame.depth < np.median(frame.depth) - 0.03] = GLASS.liquid.colour
    assert (painted != frame.rgb).any(axis=-1).mean() > 0.05
    reading = read_spill(dataclasses.replace(frame, rgb=painted), glass, GLASS)
    assert len(reading.patches) == 1 and reading.quantity == pytest.approx(ML_PER_DROP, rel=0.1)


def test_a_spill_round_the_glass_is_not_taken_for_the_table_under_the_level(cell):
    """Puddles all round the glass cover its table ring: the level is still read above the table."""
    spilt = [((0.06 * np.cos(a), 0.06 * np.sin(a)), 1) for a in np.radians([0, 72, 144, 216, 288])]
    frame, glass = _look(cell, 10, spilt=spilt)
    assert read_level(frame, glass, GLASS).quantity == pytest.approx(10 * ML_PER_DROP, abs=0.3 * ML_PER_DROP)


def test_a_spill_read_survives_a_camera_pose_error(cell):
    frame, glass = _look(cell, 15, over=(0.07, 0.0), spilt=[((0.08, 0.03), 2)])
    error = make_T([0.004, -0.003, 0.008], Rotation.from_euler("xy", [1.5, -1.0], degrees=True).as_matrix())
    believed = dataclasses.replace(frame, T_base_cam=frame.T_base_cam @ error)
    assert read_spill(believed, glass, GLASS).quantity == pytest.approx(2 * ML_PER_DROP, rel=0.1)


def test_a_clear_liquid_is_not_read_as_nothing_spilt(cell):
    """A liquid without a colour cannot be told from the table: the check refuses, it does not say "none"."""
    clear = dataclasses.replace(GLASS, liquid=dataclasses.replace(GLASS.liquid, colour=None))
    frame, glass = _look(cell, 15, spilt=[((0.07, 0.0), 1)])
    with pytest.raises(VisionError, match="no colour \\(a clear liquid\\).*not looked for"):
        read_spill(frame, glass, clear)
    assert read_level(frame, glass, clear).quantity == pytest.approx(15 * ML_PER_DROP, abs=0.3 * ML_PER_DROP)


@pytest.mark.parametrize("liquid, message", [
    ({"radius": 0.05, "floor": 0.006, "step": 6.4}, "radius: must be a number in \\(0, 0.035\\)"),
    ({"radius": 0.03, "floor": -0.001, "step": 6.4}, "floor: must be a number in \\[0, 0.1\\)"),
    ({"radius": 0.03, "floor": 0.006, "step": -1}, "step: must be a number in \\[0, inf\\)"),
    ({"radius": 0.03, "floor": 0.006}, "must be a mapping of floor, radius, step and optionally colour"),
    ({"radius": 0.03, "floor": 0.006, "step": 6.4, "colour": [0, 0, 300]}, "colour: must be \\[r, g, b\\], integers 0-255"),
])
def test_a_bad_liquid_entry_names_the_field(liquid, message):
    doc = {"objects": {"cup": {"tag_id": 3, "marker_size": 0.03, "height": 0.1, "width": 0.07, "liquid": liquid}}}
    with pytest.raises(GlossaryError, match=f"objects.cup.liquid.*{message}"):
        parse_glossary(doc, "g.yaml")


class _LateFrames:
    """A vision service whose frames come back `late` seconds of the clock after they are asked for (a run
    in real time: a render and a detection later)."""

    def __init__(self, clock, late: float):
        from concurrent.futures import Future

        self.glossary, self.clock, self.late, self._future = load_glossary(), clock, late, Future
        self.pending: list = []

    def now(self) -> float:
        return self.clock.now()

    def measure(self, fn, after):
        request = self._future()
        self.pending.append((self.now() + self.late, request))
        return request

    def deliver(self, reading) -> None:
        for due, request in [p for p in self.pending if p[0] <= self.now()]:
            request.set_result(reading)
            self.pending.remove((due, request))


@pytest.mark.parametrize("late, status", [(0.5, "SUCCESS"), (1.5, "FAILURE")])
def test_a_look_waits_for_a_frame_that_comes_after_its_settle_but_not_for_ever(tmp_path, late, status):
    from bt_runtime import Context, load_tree
    from bt_runtime.core.clock import SteppedClock
    from perception.liquid import LevelReading

    clock = SteppedClock()
    vision = _LateFrames(clock, late)
    path = tmp_path / "tree.yaml"
    path.write_text("version: 1\nroot: {LiquidLevel: {at: {position: [0.5, 0.1, 0.0]}, quantity: 50}}\n")
    tree = load_tree(path, context=Context(clock=clock, services={"vision": vision}))
    for _ in range(150):
        tree.tick()
        if tree.root.status.name != "RUNNING":
            break
        clock.wait(0.02)
        vision.deliver(LevelReading(0.0078, 50.2, 400, 900, 0.0))
    assert tree.root.status.name == status, tree.root.feedback_message
    if status == "FAILURE":
        assert "no frame taken since the look began" in tree.root.feedback_message
