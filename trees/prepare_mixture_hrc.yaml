version: 2
name: prepare_mixture_hrc
description: >
  prepare_mixture with a person helping (the thesis' section 4.7.4): the bottles start corked, the glass
  open; for each recipe item the arm takes the bottle, brings it to the person, who uncorks it while the
  arm holds it, pours, and gives the bottle back to the person, who corks it and puts it away; then it
  takes the glass, brings it to the person, who puts the lid on while the arm holds it, shakes it and
  gives it to the person. No answer within the timeout (asked three times at a handover): the object put back
  where it stood, home, and the task fails. The recipe and the methods come from mixture.yaml.
include: [mixture.yaml, handover.yaml]
setup:
  open: [glass]   # as in the thesis: the glass starts open, the bottles corked
blackboard:
  timeout: 60
expect:
  pick:
    - each: {items: "{recipe}", as: drink, expect: {held: {object: "{drink.bottle}"}}}
    - held: {object: glass}
  pour:
    - each: {items: "{recipe}", as: drink, expect: {poured: {bottle: "{drink.bottle}", quantity: "{drink.quantity}"}}}
    - not_spilled
  shake:
    - shaken: {object: glass, capped: true, like: shake}   # at the demonstrations' frequency and amplitude (10 %)
  place:                                 # every bottle given back, corked and standing; the glass served
    - each: {items: "{recipe}", as: drink, expect: {with_person: {object: "{drink.bottle}"}}}
    - each: {items: "{recipe}", as: drink, expect: {capped: {container: "{drink.bottle}"}}}
    - each: {items: "{recipe}", as: drink, expect: {upright: {object: "{drink.bottle}"}}}
    - with_person: {object: glass}
root:
  Sequence:
    name: prepare a mixture with help
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: LIQUID_IN_GLASS, glass_at: "{=}", quantity: null, out: "{glass_holds}"}
      - ForEach:
          items: "{recipe}"
          as: drink
          child:
            SubTree: {ref: POUR_WITH_HELP, _autoremap: true, bottle: "{drink.bottle}", tilt: "{drink.tilt}", top_up: "{drink.top_up}", quantity: "{drink.quantity}", since: "{glass_holds}", holds: "{glass_holds}", pick_method: "{bottle_pick_method}", view: "{drink.view}"}
      - SubTree: {ref: HOME}
      - SubTree: {ref: SHAKE_AND_SERVE, duration_scale: "{shake_scale}", method: "{shake_method}", pick_method: "{glass_pick_method}", timeout: "{=}"}
      - SubTree: {ref: HOME}
