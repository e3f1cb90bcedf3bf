version: 1
name: prepare_mixture_hrc
description: >
  prepare_mixture with a person helping (the thesis' section 4.7.4): everything starts closed; the arm
  asks the person to uncork both bottles and open the glass, pours the recipe, asks them to put the lid
  on the glass, shakes it and puts it back. No answer within the timeout: home, and the task fails.
include: [common.yaml]
blackboard:
  recipe:
    # put: where the bottle goes afterwards, from where it stood (bottle_a moves aside: bottle_b is taken
    # with the wrist over bottle_a's place)
    - {bottle: bottle_a, quantity: 20, tilt: 80, put: [-0.08, -0.03, 0.015]}
    - {bottle: bottle_b, quantity: 13, tilt: 66, put: [0.0, 0.0, 0.015]}
  shake_scale: 1.0
  pour_method: dmp
  place_method: dmp
  shake_method: dmp
  timeout: 60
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
    name: prepare a mixture with help
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: ASK, prompt: "Please uncork bottle A", action: "uncap:bottle_a", timeout: "{timeout}"}
      - SubTree: {ref: ASK, prompt: "Please uncork bottle B", action: "uncap:bottle_b", timeout: "{timeout}"}
      - SubTree: {ref: ASK, prompt: "Please take the lid off the glass", action: "uncap:glass", timeout: "{timeout}"}
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - ForEach:
          items: "{recipe}"
          as: drink
          child:
            SubTree: {ref: POUR_DRINK, bottle: "{drink.bottle}", glass_at: "{glass_at}", tilt: "{drink.tilt}", put: "{drink.put}", pour_method: "{pour_method}", place_method: "{place_method}"}
      - SubTree: {ref: HOME}
      - SubTree: {ref: ASK, prompt: "Please put the lid on the glass", action: "cap:glass", timeout: "{timeout}"}
      - SubTree: {ref: SHAKE, duration_scale: "{shake_scale}", method: "{shake_method}"}
      - SubTree: {ref: HOME}
