"""The xArm controller's modes and states by name, as xarm-python-sdk and the wire protocol number them;
the driver (`robot.py`) and the emulated controller (`emulator/controller.py`) read the same names."""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    """`set_mode` values (they take effect at `set_state(State.START)`)."""

    POSITION = 0   # queued Cartesian moves (set_position): the controller's command cache
    SERVO = 1      # streamed set_servo_cartesian targets, one per control period
    TEACH = 2      # joint teaching: free drive by hand


class State(IntEnum):
    """`get_state` answers, and `set_state` commands (START, PAUSED, STOPPED)."""

    START = 0          # a command only: enable motion in the pending mode; the arm then reports READY
    MOVING = 1
    READY = 2          # the SDK's "sleeping": enabled, nothing to do
    PAUSED = 3         # the command cache is held; START resumes it, STOPPED drops it
    STOPPED = 4
    MODE_CHANGE = 5    # set_mode was called: stopped until START
    DECELERATING = 6


MOVING_STATES = (State.MOVING, State.DECELERATING)
