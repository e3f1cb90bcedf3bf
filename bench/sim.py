"""Simulation cost: real-time factor of the full cell (physics only; liquid at rest and while pouring;
with the wrist camera at 10 Hz) and milliseconds per 640x480 RGB-D frame (against the same frame drawn the
way it was first done: mujoco.Renderer, two passes, MuJoCo's default visual quality).
Goals: >= 20x at rest, >= 5x pouring, >= 5x with the camera, <= 10 ms a frame.
Baseline (measured in the same run): the bare arm model stepped the same way."""

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from drivers.sim import CONTROL_DT, SimCell, SimRobot, load_model  # noqa: E402
from drivers.sim.teacher import Teacher, run_steps  # noqa: E402


def rtf(step, seconds):
    t = time.perf_counter()
    sim = step(seconds)
    return sim / (time.perf_counter() - t)


def ms_per_call(fn, n=20):
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1000


def two_pass_renderer(cell):
    """The frame before the rendering fixes, on the same scene: mujoco.Renderer drawing colour and depth in
    two passes, with MuJoCo's default visual quality (4x multisampling, fine tessellation, the headlight)
    and the floor drawn."""
    model = load_model()
    model.geom_group[model.geom("floor").id] = 0
    q = model.vis.quality
    q.offsamples, q.numslices, q.numstacks, q.numquads = 4, 28, 16, 4
    model.vis.headlight.active = 1
    data = mujoco.MjData(model)
    data.qpos[:] = cell.data.qpos
    mujoco.mj_forward(model, data)
    r = mujoco.Renderer(model, 480, 640)

    def frame():
        r.update_scene(data, camera="wrist_cam")
        r.render()
        r.enable_depth_rendering()
        r.render()
        r.disable_depth_rendering()
    return frame


def main():
    arm = load_model("xarm6")
    d = mujoco.MjData(arm)
    base = rtf(lambda s: (mujoco.mj_step(arm, d, int(s / arm.opt.timestep)), s)[1], 5.0)
    cell = SimCell()
    SimRobot(cell)
    rest = rtf(lambda s: (cell.step(s), s)[1], 5.0)

    robot = cell._controllers[0]
    cell.reset(0)
    robot.reset()
    teacher = Teacher(cell, np.random.default_rng(0))
    setup, steps = teacher.demo("pour", robot)
    run_steps(robot, cell, setup, None, CONTROL_DT)
    t0, wall = cell.time, time.perf_counter()
    run_steps(robot, cell, steps, None, 0.05)
    pour = (cell.time - t0) / (time.perf_counter() - wall)
    poured = cell.in_glass

    cell.reset(0)
    frame_ms = ms_per_call(cell.render)
    before_ms = ms_per_call(two_pass_renderer(cell))
    def with_camera(seconds):
        for _ in range(int(seconds * 10)):
            cell.step(0.1)
            cell.render()
        return seconds
    cam = rtf(with_camera, 3.0)
    print(f"bare arm (baseline)        {base:7.1f}x real time")
    print(f"cell, liquid at rest       {rest:7.1f}x  ({rest / base:.2f} of baseline; goal 20x)")
    print(f"cell, pouring (demo)       {pour:7.1f}x  ({pour / base:.2f} of baseline; goal 5x, in_glass {poured})")
    print(f"cell + RGB-D at 10 Hz      {cam:7.1f}x  ({cam / base:.2f} of baseline, {cam / rest:.2f} of the cell at "
          f"rest; goal 5x)")
    print(f"640x480 RGB-D frame        {frame_ms:7.1f} ms (goal 10 ms; {before_ms / frame_ms:.1f}x faster than two "
          f"passes at default quality, {before_ms:.1f} ms; MUJOCO_GL={os.environ['MUJOCO_GL']})")


if __name__ == "__main__":
    main()
