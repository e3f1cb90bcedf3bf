version: 2
name: stack_cubes
description: >
  A task built from the shared subtrees only (the worked example of docs/tasks.md): put `top` on `base`,
  both cubes, and check with the camera that it stands there. LOCATE finds the base from the cubes'
  view before the pick (a held cube hides part of the wrist camera's view), PICK takes the top cube,
  PLACE opens the gripper a cube's height above the base's centre plus the place demos' own 1 cm drop,
  and a look from the cubes' view checks where the top cube landed.
include: [../common.yaml]
blackboard:
  top: red_cube
  base: blue_cube
  method: dmp
expect:
  pick:
    - held: {object: "{top}"}
  stack:
    - on_top_of: {object: "{top}", support: "{base}"}
    - upright: {object: "{top}", on_table: false}
root:
  Sequence:
    name: stack the cubes
    children:
      - SubTree: {ref: LOCATE, object: "{base}", views: [cubes, table], grasp: position, out: "{base_at}"}
      - SubTree: {ref: PICK, object: "{top}", method: "{=}"}
      - SubTree: {ref: PLACE, spot: "{base_at}", offset: [0.0, 0.0, 0.05], method: "{=}"}
      - SubTree: {ref: LOOK, view: cubes}
      - ObjectAt: {name: on the base, object: "{top}", at: "{base_at}", tolerance: 0.015}
