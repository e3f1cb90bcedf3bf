"""The faults `XArmEmulator.inject` causes, by name (light: the command line lists them without MuJoCo)."""

FAULTS = {
    "collision": "controller error C31 (collision)",
    "servo-speed": "controller error C60 (servo speed)",
    "gripper": "the gripper's error register set (the SDK then answers 102)",
    "gripper-stuck": "the fingers stop where they are; targets accepted, no error",
    "drop-reports": "the report sockets closed",
    "close-command": "the command socket closed",
    "restart": "the controller restarts (sockets closed, power-on state)",
    "pause": "another client's set_state(3) (a safeguard input)",
    "resume": "another client's set_state(0) (the safeguard released)",
    "operator-stop": "another client's set_state(4) (a stop input, Studio's stop)",
    "reconfigure": "another client re-writes the TCP offset (a system reset follows)",
    "foreign-servo": "another client's servo target 5 mm above the commanded pose (mode 1)",
    "pull-cable": "the Ethernet cable pulled: no replies, no reports, no socket closed",
    "plug-cable": "the cable plugged back in",
}
