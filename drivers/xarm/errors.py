"""The xArm controller's error and warning codes and the SDK's return codes, as clear messages.

Meanings follow UFACTORY's published tables (xArm-Python-SDK `xarm_api_code.md` and the controller
error list); each entry adds what a person should do about it. `RobotError.code` keeps the number.
"""

from __future__ import annotations

from ..robot import RobotError

# Controller error codes (the report's `error_code`, shown as C<code> in xArm Studio).
CONTROLLER_ERRORS: dict[int, str] = {
    1: "the emergency stop button on the control box is pushed in: release it, then recover",
    2: "the emergency-stop IO of the control box is triggered: restore it, then recover",
    3: "the emergency stop button of the three-state switch is pressed: release it, then recover",
    10: "servo motor error: power-cycle the arm; call UFACTORY support if it repeats",
    **{10 + j: f"servo motor {j} error: power-cycle the arm" for j in range(1, 8)},
    18: "force-torque sensor communication error: check the sensor's cable",
    19: "end-effector (gripper) communication error: check the gripper cable and its baud rate",
    21: "kinematic error: re-plan the path",
    22: "self-collision: the arm was about to hit itself; re-plan the path",
    23: "a joint angle exceeds its limit: move the joint back into range (manual mode)",
    24: "speed exceeds the limit: the arm may be near a singularity; lower speed or acceleration",
    25: "planning error: re-plan the path or lower the speed",
    26: "Linux real-time error in the controller: power-cycle the control box",
    27: "command reply error: reconnect; power-cycle the control box if it repeats",
    28: "end-module communication error: power-cycle the arm",
    30: "feedback speed exceeds the limit",
    31: "collision caused abnormal current: check for a collision and the payload setting",
    32: "three-point circle calculation error: the circle's points are collinear or too close",
    33: "controller GPIO error",
    34: "recording timeout: a trajectory recording ran past its limit",
    35: "safety boundary reached: the TCP left the configured workspace box; "
        "move it back inside in manual mode",
    36: "too many delay or position-detection commands queued",
    37: "abnormal movement in manual mode: release the arm, then recover",
    38: "abnormal joint angle: stop the arm and call UFACTORY support",
    39: "abnormal communication between the power board's ICs: power-cycle the control box",
    40: "no inverse-kinematics solution for the commanded pose",
    50: "six-axis force-torque sensor read error",
    51: "six-axis force-torque sensor: setting its mode failed",
    52: "six-axis force-torque sensor: setting its zero failed",
    53: "six-axis force-torque sensor overloaded or reading beyond its limit",
    60: "linear speed exceeded the limit in servo mode: the streamed set_servo_cartesian targets arrived "
        "faster than 1.2 times the linear speed limit allows (check for late or bunched servo commands)",
    110: "robot arm base board communication error: check the arm's cable",
    111: "control box external RS-485 device communication error",
}

# Controller warning codes (the report's `warn_code`).
CONTROLLER_WARNINGS: dict[int, str] = {
    11: "command cache full: more motion commands were sent than the controller can queue",
    12: "command parameter error",
    13: "the command does not exist",
    14: "the command has no solution",
    15: "modbus command cache full",
}

# Return codes of the SDK's calls (0 is success).
API_CODES: dict[int, str] = {
    -9: "emergency stop",
    -8: "out of range",
    -7: "joint angle limit",
    -6: "cartesian position limit",
    -4: "command does not exist",
    -2: "the arm is not ready: motion is not enabled or the state is not set",
    -1: "the arm is not connected",
    1: "the controller has an uncleared error",
    2: "the controller has an uncleared warning",
    3: "no response in time",
    8: "sending the command failed (network)",
    9: "the state is not ready to move",
    10: "the result is invalid",
    11: "other error",
    12: "parameter error",
    20: "wrong RS-485 host id (tool or control-box bus)",
    21: "the modbus baud rate is not supported",
    22: "the tool modbus baud rate is not the end effector's",
    23: "the modbus reply has the wrong length",
    100: "waiting for the motion to finish timed out",
    101: "checking the state while waiting failed too often",
    102: "the end effector (gripper) has a fault: check it, then clear its error",
    103: "the end effector (gripper) is not enabled",
}


def describe_error(code: int) -> str:
    """`C<code>: meaning` for a controller error code."""
    return f"C{code}: {CONTROLLER_ERRORS.get(code, 'controller error (see the xArm manual, chapter 7)')}"


def describe_warning(code: int) -> str:
    """`W<code>: meaning` for a controller warning code."""
    return f"W{code}: {CONTROLLER_WARNINGS.get(code, 'controller warning')}"


def controller_error(code: int, context: str = "") -> RobotError:
    """A RobotError carrying a controller error code and its meaning."""
    prefix = f"{context}: " if context else ""
    return RobotError(f"{prefix}xArm controller error {describe_error(code)}", code=code)


def sdk_code(ret) -> int:
    """An SDK call's return code: a few calls (`set_fence_mode`, `set_collision_rebound`) return `[code]`."""
    if isinstance(ret, (list, tuple)):
        ret = ret[0] if ret else -1
    return int(ret)


def check(ret, call: str, error_code: int = 0, warn_code: int = 0) -> None:
    """Raise a RobotError when an SDK call returned non-zero, naming the call and the cause."""
    ret = sdk_code(ret)
    if ret == 0:
        return
    if ret == 1 and error_code:
        raise controller_error(error_code, f"{call} refused")
    if ret == 2 and warn_code:
        raise RobotError(f"{call} refused: xArm warning {describe_warning(warn_code)}", code=warn_code)
    raise RobotError(f"{call} failed with SDK code {ret}: {API_CODES.get(ret, 'unknown code')}")
