version: 2
name: pick_and_place
description: >
  PICK a cube, PLACE it on a free spot of the tray and see that it is there (the thesis' first task).
include: [common.yaml, checks.yaml]
blackboard:
  object: red_cube
  target: tray
  pick_method: dmp
  place_method: dmp
expect:
  pick:
    - held: {object: "{object}"}
  place:
    - placed: {object: "{object}", target: "{target}"}
root:
  Sequence:
    name: pick and place
    children:
      - SubTree: {ref: PICK_PLACE_CHECKED, _autoremap: true, offset: [0.0, 0.0, 0.025]}
      - SubTree: {ref: HOME}
