version: 2
name: pour_drink_hrc
description: >
  pour_drink with a person helping (the thesis' section 4.7.4): the bottle starts corked, the glass open;
  the arm takes the bottle, brings it to the person, who uncorks it while the arm holds it, pours, and
  gives the bottle back to the person, who corks it and puts it away. No answer within the timeout
  (asked three times at a handover): the arm puts the bottle back where it stood, goes home, and the task fails.
include: [common.yaml, handover.yaml]
setup:
  open: [glass]   # as in the thesis: the glass starts open, the bottle corked
blackboard:
  bottle: bottle_a
  quantity: 125   # mL, as pour_drink
  tilt: 80
  top_up: [84, 88, 92]   # as pour_drink: the tilts of further pours while the glass holds too little
  pour_method: dmp
  bottle_view: drinks_side   # bottle_a is looked at from the cubes' side (POUR_WITH_HELP's `view`)
  bottle_pick_method: straight   # straight (scripted moves) or the learned side pick: dmp, gmm, bc
  timeout: 60
expect:
  pick:
    - held: {object: "{bottle}"}
  pour:
    - poured: {bottle: "{bottle}", quantity: "{quantity}"}
    - contains: {container: glass, quantity: "{quantity}"}
    - not_spilled
  place:                                 # given back: the person corks it and stands it in their corner
    - with_person: {object: "{bottle}"}
    - capped: {container: "{bottle}"}
    - upright: {object: "{bottle}"}
root:
  Sequence:
    name: pour a drink with help
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: LIQUID_IN_GLASS, glass_at: "{=}", quantity: null, out: "{glass_holds}"}
      - SubTree: {ref: POUR_WITH_HELP, _autoremap: true, since: "{glass_holds}", holds: "{glass_holds}", pick_method: "{bottle_pick_method}", view: "{bottle_view}"}
      - SubTree: {ref: HOME}
