version: 2
name: pour_drink
description: >
  Look into the glass, pick the bottle, pour a quantity over the glass, put the bottle back, check that
  the glass still stands where it was and look into it again to check what was poured (the thesis'
  third task). The
  bottle and the glass start open. `quantity` is in mL; `tilt` (degrees) sets it: a full bottle of this
  cell stops pouring once it has emptied down to the tilt's threshold (40 deg full .. 100 deg empty), so
  measured: 60 deg pours 45 mL, 70 deg 77, 80 deg 129 (docs/tasks.md).
include: [common.yaml]
setup:
  open: [bottle_a, bottle_b, glass]   # whichever bottle is poured (`bottle`) starts open, as does the glass
blackboard:
  bottle: bottle_a
  quantity: 125   # mL (tilt 80 pours 20 drops of the simulated liquid, 129 mL; the thesis poured 100 mL: docs/tasks.md)
  tilt: 80
  top_up: [84, 88, 92]   # the tilts of further pours while the glass holds too little (a bottle short of full)
  pour_method: dmp
  place_method: dmp
  bottle_view: drinks_side   # bottle_a is looked at from the cubes' side, where it is taken and put back (POUR_WITH_HELP's `view`)
  bottle_pick_method: straight   # straight (scripted moves) or the learned side pick: dmp, gmm, bc
expect:
  pick:
    - held: {object: "{bottle}"}
  pour:
    - poured: {bottle: "{bottle}", quantity: "{quantity}"}
    - contains: {container: glass, quantity: "{quantity}"}
    - not_spilled
  place:                                 # put back where it stood, as the thesis' place(ID_drink)
    - upright: {object: "{bottle}"}
    - near: {object: "{bottle}", of: start, within: 0.02}
root:
  Sequence:
    name: pour a drink
    children:
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: LIQUID_IN_GLASS, glass_at: "{=}", quantity: null, out: "{glass_holds}"}
      - SubTree: {ref: POUR_DRINK, _autoremap: true, since: "{glass_holds}", holds: "{glass_holds}", pick_method: "{bottle_pick_method}", view: "{bottle_view}", put_view: "{bottle_view}"}
      - SubTree: {ref: HOME}
