"""A commanding client: starts a long motion, then heartbeats from its one thread until the test kills it.

`python bus_client_proc.py DRIVER_PORT`."""

import sys
import time

from bus_fakes import loopback

from bt_runtime.bus.session import Bus
from drivers.remote import RemoteRobot

bus = Bus(loopback(connect=[int(sys.argv[1])]))
robot = RemoteRobot(bus)
motion = robot.move_to([0.6, 0.3, 0.5], [1, 0, 0, 0], speed=0.05)
print(f"moving: {motion.status}", flush=True)
while True:
    robot.heartbeat()
    time.sleep(0.02)
