"""The real xArm6: the driver over xarm-python-sdk (`robot`), its error tables (`errors`), the mode-0
waypoint post-processing (`waypoints`) and an emulated controller for tests and CI (`emulator`).

Nothing is imported here, so that registering the CLI commands stays cheap."""
