"""An emulated xArm controller backed by the MuJoCo cell, for the real SDK over loopback.

`XArmEmulator` (server) speaks the controller's wire protocol (`wire`), runs its state machine
(`controller`, `motion`, the TCP offset in `frames`), emulates the gripper on the tool RS-485 (`modbus`) and
moves the simulated arm (`arm`); `faults` names what it can inject; `bt-runtime xarm-emulator` (`cli`)
starts one.
MuJoCo is imported only when the emulator itself is used.
"""

__all__ = ["FAULTS", "Ports", "ReportRates", "XArmEmulator"]


from .faults import FAULTS


def __getattr__(name):
    if name in __all__:
        from . import server
        return getattr(server, name)
    raise AttributeError(f"module 'drivers.xarm.emulator' has no attribute {name!r}")
