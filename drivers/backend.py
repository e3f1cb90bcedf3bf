"""Backend factories (entry points `sim` and `xarm` of the group bt_runtime.backends).

`make_sim`: the MuJoCo cell in lock-step with the runner: a SteppedClock whose stepper advances physics by
each tick's period. Services: "robot" (SimRobot) and "sim" (the SimCell: model, data, ground truth, the
simulated person). `make_xarm`: the real arm over xarm-python-sdk with wall-clock time.
`add_run_arguments`: the options of `bt-runtime run` these backends, the simulated cell and person read.
The simulated cell also names its places (service "places": `drivers.places`).
"""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Any

from bt_runtime.cli.argtypes import non_negative_number, positive_number
from bt_runtime.core.backend import Backend, settings
from bt_runtime.core.clock import SteppedClock, WallClock
from bt_runtime.util.errors import UserError

from .places import scene_places
from .robot import Limits, RobotError

EXECUTIONS = ("stream", "waypoints")  # how the xArm driver sends motions (drivers.xarm.robot)

HUMAN_OPTIONS = ("sim", "refuse", "silent", "misplace")  # the simulated person's modes (option `human`, drivers.sim.human)


def add_limit_arguments(parser) -> None:
    """The safety limits a user lowers on first contact with an arm (`--max-tcp-speed`, `--max-tcp-acc`):
    options of every command that drives a robot, read by `limits_from`."""
    group = parser.add_argument_group("safety limits (lower only; e.g. --max-tcp-speed 0.1 for a first run)")
    default = Limits()
    group.add_argument("--max-tcp-speed", type=positive_number, metavar="M/S",
                       help=f"TCP speed limit (default {default.max_tcp_speed:g} m/s, the most allowed)")
    group.add_argument("--max-tcp-acc", type=positive_number, metavar="M/S2",
                       help=f"TCP acceleration limit (default {default.max_tcp_acc:g} m/s^2, the most allowed)")


def limits_from(options: dict[str, Any]) -> Limits:
    """The `Limits` with the `--max-tcp-*` options applied (each may only lower its default: UserError)."""
    given, default = settings(options), Limits()
    lowered = {}
    for name in ("max_tcp_speed", "max_tcp_acc"):
        value = given.get(name)
        if value is None:
            continue
        if not 0 < float(value) <= getattr(default, name):
            raise UserError(f"--{name.replace('_', '-')} {float(value):g}: must be above 0 and at most the default "
                            f"{getattr(default, name):g} (limits can only be lowered)")
        lowered[name] = float(value)
    return replace(default, **lowered)


def add_execution_arguments(parser) -> None:
    """How the xArm executes a path: `--execution`, and the waypoints' thinning (the thesis' Table 4.6)."""
    parser.add_argument("--execution", choices=EXECUTIONS,
                        help="with --robot xarm: stream servo targets (default) or feed blended waypoints (the "
                             "thesis' set_position post-processing)")
    thin = parser.add_argument_group("waypoints (--execution waypoints; the thesis' Table 4.6 and its ranges)")
    thin.add_argument("--blend-radius", type=positive_number, metavar="MM", dest="blend_radius_mm",
                      help="blending radius between waypoints, 10-30 mm (RADIUS; default 10)")
    thin.add_argument("--dist-min-mm", type=positive_number, metavar="MM",
                      help="keep a pose once this far from the last kept, 10-30 mm (DIST_MIN_MM; default 10)")
    thin.add_argument("--dist-min-deg", type=positive_number, metavar="DEG",
                      help="... or turned this much, 1-3 deg (DIST_MIN_RAD; default 2)")


def add_run_arguments(parser) -> None:
    """`run`'s options for the xarm backend (`--ip`, `--execution`), the remote one (`--driver-timeout`), the
    safety limits, the sim backend's randomised cell (`--randomize`) and its simulated person (`--human*`);
    they reach the backend and the service as options of the same names (`bt_runtime.core.backend.settings`)."""
    parser.add_argument("--ip", metavar="IP", help="the real arm's address (--robot xarm)")
    parser.add_argument("--on-interrupt", choices=("fail", "ask"), default="fail",
                        help="with --robot xarm, when someone else pauses or stops the arm mid-motion: fail the "
                             "motion (default), or ask the operator (`bt-runtime hri`) to re-arm it and go on")
    parser.add_argument("--places", metavar="FILE",
                        help="the cell's named places, `places: {NAME: pose}` (where the trees' {place: NAME} poses "
                             "are: the person's handover spot `human`); the simulated cell names its own")
    add_execution_arguments(parser)
    add_limit_arguments(parser)
    parser.add_argument("--driver-timeout", type=positive_number, metavar="S",
                        help="with --robot remote: fail commands and motions when the driver is silent this long "
                             "(default 0.5 s)")
    sim = parser.add_argument_group("simulated cell and person (MuJoCo)")
    sim.add_argument("--randomize", metavar="LEVEL|FILE",
                     help="a randomised cell, drawn from --seed: level 0, 1 or 2, or a scenario YAML file "
                          "(as `eval --randomize`; drivers/sim/randomize.py)")
    add_scene_argument(sim)
    sim.add_argument("--human", choices=HUMAN_OPTIONS, default="sim",
                     help="does what is asked and confirms (sim), refuses, never answers, or does what is asked to a "
                          "held object but stands it on the table instead of giving it back (misplace; default sim)")
    sim.add_argument("--human-delay", type=non_negative_number, metavar="S", help="reaction time in sim seconds (default 2)")
    sim.add_argument("--human-jitter", type=non_negative_number, metavar="S", help="random spread of the reaction time")


def add_scene_argument(parser) -> None:
    """`--scene`: the simulated cell's scene (run's and eval's)."""
    parser.add_argument("--scene", metavar="NAME|FILE",
                        help="the simulated cell: a scene of drivers/sim/assets (default scene; scene_insert: the "
                             "cell with the peg and the hole block) or an .xml file")


def make_sim(options: dict[str, Any]) -> Backend:
    """Options: seed (object placement; None = nominal), the safety limits (`limits_from`), scene (name in drivers/sim/assets or .xml path),
    headless (default True; False opens MuJoCo's passive viewer, which needs a display), randomize (a level
    0, 1, 2 or a scenario file: drivers/sim/randomize.py; the draw is the service "randomization")."""
    from .sim import SimCell, SimRobot, randomize
    from .sim.setup import CellCaps

    seed = options.get("seed")
    try:
        cell = SimCell(settings(options).get("scene"), seed=None if seed is None else int(seed))
        scenario = randomize.draw(randomize.spec(settings(options).get("randomize")), seed)
        randomize.apply(cell, scenario)
    except (FileNotFoundError, ValueError) as exc:
        raise UserError(f"cannot build the simulated cell: {exc}") from None
    robot = SimRobot(cell, limits_from(options))
    clock = SteppedClock()
    clock.add_stepper(cell.step)
    if options.get("headless", True) is False:
        clock.add_stepper(_viewer(cell))
    caps = CellCaps(cell)
    return Backend(clock, {"robot": robot, "sim": cell, "randomization": scenario, "setup": caps,
                           "capping_station": caps, "places": scene_places(cell.model, cell.data)})


def _viewer(cell):
    try:
        import mujoco.viewer
        handle = mujoco.viewer.launch_passive(cell.model, cell.data)
    except Exception as exc:  # noqa: BLE001 - any GLFW/display failure means the same thing to the user
        raise UserError(f"cannot open the MuJoCo viewer ({exc}); run headless") from None
    return lambda _dt: handle.sync()


def make_xarm(options: dict[str, Any]) -> Backend:
    """Options: ip (required), execution ("stream" or "waypoints"), the safety limits (`limits_from`). A missing SDK or an unreachable arm is a UserError. Unless a camera is
    configured in this process (option or env BT_RUNTIME_CAMERA, see perception.provider), the backend
    joins the bus (service "bus", bus options as `add_bus_arguments` names them): vision then comes from
    whoever publishes it there (`bt-runtime serve vision` beside the camera, or `xarm-emulator --vision`)."""
    given = settings(options)
    ip = given.get("ip")
    if not ip:
        raise UserError("the xarm backend needs the arm's address: --ip IP")
    limits = limits_from(options)
    try:
        from .xarm.robot import XArmRobot
        from .xarm.waypoints import Thinning
    except ImportError as exc:
        raise UserError(f"the xarm backend needs xarm-python-sdk (pip install 'bt-runtime[real]'): {exc}") from None
    thinning = {name: given.get(name) for name in ("blend_radius_mm", "dist_min_mm", "dist_min_deg")}
    try:
        robot = XArmRobot(str(ip), limits, execution=given.get("execution") or EXECUTIONS[0],
                          thinning=Thinning.checked(**thinning) if any(v is not None for v in thinning.values()) else None)
    except (RobotError, OSError, ConnectionError) as exc:
        raise UserError(f"cannot reach the xArm at {ip}: {exc}") from None
    services: dict[str, Any] = {"robot": robot}
    if given.get("on_interrupt") == "ask":
        from .rearm import OperatorReArm

        services["rearm"] = OperatorReArm()
    if options.get("camera") or os.environ.get("BT_RUNTIME_CAMERA"):
        return Backend(WallClock(), services)
    from bt_runtime.bus.session import Bus, BusConfig  # zenoh only for vision over the bus

    try:
        bus = Bus(BusConfig.from_options(settings(options)))
    except BaseException:
        robot.close()
        raise
    return Backend(WallClock(), {"bus": bus, **services})  # closed last added first: the arm first
