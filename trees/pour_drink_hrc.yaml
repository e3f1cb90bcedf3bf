version: 1
name: pour_drink_hrc
description: >
  pour_drink with a person helping (the thesis' section 4.7.4): the bottle and the glass start closed;
  the arm asks the person to uncork the bottle and to take the lid off the glass, then picks, pours and
  puts the bottle back. No answer within the timeout: the arm goes home and the task fails.
include: [common.yaml]
blackboard:
  bottle: bottle_a
  quantity: 20
  tilt: 80
  pour_method: dmp
  place_method: dmp
  timeout: 60
expect:
  pick:
    - held: {object: "{bottle}"}
  pour:
    - poured: {bottle: "{bottle}", quantity: "{quantity}"}
    - contains: {container: glass, quantity: "{quantity}"}
    - not_spilled
  place:
    - upright: {object: "{bottle}"}
root:
  Sequence:
    name: pour a drink with help
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: ASK, prompt: "Please uncork the bottle", action: "uncap:{bottle}", timeout: "{timeout}"}
      - SubTree: {ref: ASK, prompt: "Please take the lid off the glass", action: "uncap:glass", timeout: "{timeout}"}
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: POUR_DRINK, bottle: "{bottle}", glass_at: "{glass_at}", tilt: "{tilt}", pour_method: "{pour_method}", place_method: "{place_method}"}
      - SubTree: {ref: HOME}
