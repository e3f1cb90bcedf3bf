version: 2
name: collect_objects
description: >
  Detect every cube on the table (the glossary's kind), then PICK each one and PLACE it
  into the basket, each on a free spot, checked with the camera (the thesis' second task).
include: [common.yaml, checks.yaml]
blackboard:
  target: basket
  pick_method: dmp
  place_method: dmp
expect:   # every cube that was on the table ends in the target
  pick:
    - each: {items: [red_cube, green_cube, blue_cube], as: cube, expect: {held: {object: "{cube}"}}}
  place:
    - each: {items: [red_cube, green_cube, blue_cube], as: cube, expect: {placed: {object: "{cube}", target: "{target}"}}}
root:
  Sequence:
    name: collect objects
    children:
      # the bottles first, from the cubes' side: a motion is checked against what the camera has seen, and
      # at level 2 the arm, never shown them, swept a bottle standing by the basket off the table (seed 4015)
      - SubTree: {ref: LOOK, view: drinks_side}
      - DetectObjects: {out: "{drinks}", kind: bottle}
      - SubTree: {ref: LOOK, view: cubes}
      - DetectObjects: {out: "{objects}", kind: cube}   # by the glossary's kind, not by name
      - CheckBlackboard: {key: objects, exists: true}
      - ForEach:
          items: "{objects}"
          as: object
          child:
            SubTree: {ref: PICK_PLACE_CHECKED, _autoremap: true, name: collect one}
      - SubTree: {ref: HOME}
