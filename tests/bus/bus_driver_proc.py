"""A driver process for the tests: a PointRobot served on the bus (`python bus_driver_proc.py PORT WATCHDOG`)."""

import logging
import sys

from bus_fakes import PointRobot, loopback

from bt_runtime.bus.session import Bus
from bt_runtime.cli.bus import stop_on_sigterm
from drivers.remote import serve_robot

logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
port, watchdog = int(sys.argv[1]), float(sys.argv[2])
robot = PointRobot(speed=float(sys.argv[3]) if len(sys.argv) > 3 else 0.2)
stopping = stop_on_sigterm()
with Bus(loopback(listen=[port])) as bus:
    server = serve_robot(robot, bus, rate_hz=100, watchdog_s=watchdog, step=robot.step, should_stop=stopping.is_set)
print(f"watchdog stops: {server.watchdog_stops}", flush=True)
