version: 2
name: prepare_mixture
description: >
  Pour each drink of a recipe into the glass, then shake the glass and put it back (the thesis' fourth
  task). The bottles and the glass start open; used bottles are put down as the recipe item says; the
  cell's capping station puts the lid on before the shake. The recipe, the methods and POUR_RECIPE are
  in mixture.yaml, shared with prepare_mixture_hrc.
include: [mixture.yaml]
setup:
  open: [bottle_a, bottle_b, glass]   # the person left the bottles and the glass open
expect:
  pick:
    - each: {items: "{recipe}", as: drink, expect: {held: {object: "{drink.bottle}"}}}
    - held: {object: glass}
  pour:
    - each: {items: "{recipe}", as: drink, expect: {poured: {bottle: "{drink.bottle}", quantity: "{drink.quantity}"}}}
    - not_spilled
  shake:
    - shaken: {object: glass, capped: true, like: shake}   # at the demonstrations' frequency and amplitude (10 %)
  place:
    - upright: {object: glass}
    - each: {items: "{recipe}", as: drink, expect: {upright: {object: "{drink.bottle}"}}}
root:
  Sequence:
    name: prepare a mixture
    children:
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: POUR_RECIPE, _autoremap: true, pick_method: "{bottle_pick_method}"}
      - CapContainer: {container: glass}   # the cell's capping station (prepare_mixture_hrc: the person)
      - SubTree: {ref: SHAKE, duration_scale: "{shake_scale}", method: "{shake_method}", pick_method: "{glass_pick_method}"}
      - SubTree: {ref: HOME}
