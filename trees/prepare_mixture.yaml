version: 1
name: prepare_mixture
description: >
  Pour each drink of a recipe into the glass, then shake the glass and put it back (the thesis' fourth
  task). The bottles and the glass start open; used bottles are put down as the item says; the cell's capping station puts the lid on before the
  shake. Each recipe item gives the bottle, the quantity (drops) and the tilt that pours it from a full
  bottle (see docs/tasks.md for the measured tilt-to-quantity table).
include: [common.yaml]
blackboard:
  recipe:
    # put: where the bottle goes afterwards, from where it stood (bottle_a moves aside: bottle_b is taken
    # with the wrist over bottle_a's place and the table nearer the robot)
    - {bottle: bottle_a, quantity: 20, tilt: 80, put: [-0.08, -0.03, 0.015]}
    - {bottle: bottle_b, quantity: 13, tilt: 66, put: [0.0, 0.0, 0.015]}
  shake_scale: 1.0
  pour_method: dmp
  place_method: dmp
  shake_method: dmp
expect:
  pour:
    - each: {items: "{recipe}", as: drink, expect: {poured: {bottle: "{drink.bottle}", quantity: "{drink.quantity}"}}}
    - not_spilled
  shake:
    - shaken: {object: glass, capped: true}
  place:
    - upright: {object: glass}
    - each: {items: "{recipe}", as: drink, expect: {upright: {object: "{drink.bottle}"}}}
root:
  Sequence:
    name: prepare a mixture
    children:
      - SceneSetup: {uncap: [bottle_a, bottle_b, glass]}
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - ForEach:
          items: "{recipe}"
          as: drink
          child:
            SubTree: {ref: POUR_DRINK, bottle: "{drink.bottle}", glass_at: "{glass_at}", tilt: "{drink.tilt}", put: "{drink.put}", pour_method: "{pour_method}", place_method: "{place_method}"}
      - SceneSetup: {cap: [glass]}
      - SubTree: {ref: SHAKE, duration_scale: "{shake_scale}", method: "{shake_method}"}
      - SubTree: {ref: HOME}
