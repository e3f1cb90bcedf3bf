version: 1
name: prepare_mixture_hrc
description: >
  prepare_mixture with a person helping (the thesis' section 4.7.4): everything starts closed; the arm
  asks the person to uncork both bottles and open the glass, pours the recipe, asks them to put the lid
  on the glass, shakes it and puts it back. No answer within the timeout: home, and the task fails. The
  recipe, the methods and POUR_RECIPE come from mixture.yaml.
include: [mixture.yaml]
blackboard:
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
      - SubTree: {ref: POUR_RECIPE, recipe: "{recipe}", glass_at: "{glass_at}", pour_method: "{pour_method}", place_method: "{place_method}"}
      - SubTree: {ref: HOME}
      - SubTree: {ref: ASK, prompt: "Please put the lid on the glass", action: "cap:glass", timeout: "{timeout}"}
      - SubTree: {ref: SHAKE, duration_scale: "{shake_scale}", method: "{shake_method}"}
      - SubTree: {ref: HOME}
