version: 1
name: soak
description: One short episode of the soak (bench/soak.py) - move, close and open the gripper, move back.
root:
  Sequence:
    children:
      - MoveTo: {name: over the table, pose: {position: [0.40, 0.05, 0.25], orientation: [1.0, 0.0, 0.0, 0.0]}}
      - GripperClose
      - GripperOpen
      - Wait: {seconds: 0.2}
      - MoveTo: {name: home, pose: {position: [0.369, 0.0, 0.197], orientation: [1.0, 0.0, 0.0, 0.0]}}
