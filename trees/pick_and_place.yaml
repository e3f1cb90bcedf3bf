version: 1
name: pick_and_place
description: PICK a cube, PLACE it on the tray (the thesis' first task).
include: [common.yaml]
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
      - SubTree: {ref: LOCATE_TARGET, target: "{target}", out: "{spot}"}
      - SubTree: {ref: PICK, object: "{object}", method: "{pick_method}"}
      - SubTree: {ref: PLACE, spot: "{spot}", method: "{place_method}", offset: [0.0, 0.0, 0.025]}
      - SubTree: {ref: HOME}
