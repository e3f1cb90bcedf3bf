version: 1
name: tree_in_mujoco
description: Looks at the cubes from above, finds the red one, and moves over it (examples/03_tree_in_mujoco.py).
root:
  Sequence:
    children:
      - GripperOpen: {}
      - MoveTo: {pose: {position: [0.36, -0.22, 0.40], orientation: [0.7071, -0.7071, 0.0, 0.0]}}
      - LocateObject: {object: red_cube, out: "{red}"}
      - MoveTo: {pose: "{red}", offset: [0.0, 0.0, 0.15]}
      - GripperClose: {position: 400}
