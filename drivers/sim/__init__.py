"""The simulated cell in MuJoCo: the cell and its ground truth (`cell`), rendering (`render`), the simulated
arm (`robot`), the liquid (`liquid`), the seeded object layout (`scene`), the randomised cells (`randomize`), the simulated person (`human`)
and the scripted demonstrator (`teacher`); the objects' names (`names`, without MuJoCo). The names
below load their module on first use, so that importing `drivers.sim.names` imports no MuJoCo."""

from importlib import import_module

_HOMES = {"CAPS": "names", "OBJECTS": "names", "CONTROL_DT": "cell", "GRIPPER_OPEN_M": "cell",
          "HANDED_OVER": "cell", "SimCell": "cell", "load_model": "cell", "SimRobot": "robot"}
__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f".{_HOMES[name]}", __name__), name)
