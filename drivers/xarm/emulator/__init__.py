"""An emulated xArm controller backed by the MuJoCo cell, for the real SDK over loopback.

`XArmEmulator` (server) speaks the controller's wire protocol (`wire`), runs its state machine
(`controller`, `motion`) and moves the simulated arm (`arm`); `bt-runtime xarm-emulator` starts one.
"""

from .server import FAULTS, Ports, ReportRates, XArmEmulator

__all__ = ["FAULTS", "Ports", "ReportRates", "XArmEmulator"]
