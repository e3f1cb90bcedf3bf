version: 2
name: mixture
description: >
  What prepare_mixture and prepare_mixture_hrc share: the recipe, the methods and POUR_RECIPE. Each recipe
  item gives the bottle, the quantity (mL) and the tilt that pours it from a full bottle (see
  docs/tasks.md for the measured tilt-to-quantity table). Run on its own it pours the recipe from open
  bottles into the open glass.
include: [common.yaml]
setup:
  open: [bottle_a, bottle_b, glass]   # the person left the bottles and the glass open
blackboard:
  recipe:
    # put_at: where the bottle goes afterwards (a pose, or back where it stood), seen from put_view.
    # bottle_a goes aside: bottle_b is taken with the wrist over bottle_a's place; put down a fixed
    # offset from where it stood, it was in bottle_b's way in other layouts (knocked over as bottle_b was taken)
    # view: where the bottle is seen from at its place (prepare_mixture_hrc puts both back there): bottle_a from
    # the cubes' side, as the arm at the drinks' view reaches into its level-2 placement box (seed 4005)
    # top_up: the tilts of further pours while the glass holds too little (a bottle short of full)
    - {bottle: bottle_a, quantity: 125, tilt: 80, top_up: [84, 88, 92], put_at: aside, put_view: aside, view: drinks_side}
    - {bottle: bottle_b, quantity: 85, tilt: 66, top_up: [70, 74, 78], put_at: back, put_view: drinks, view: drinks}
  shake_scale: 1.0
  pour_method: dmp
  place_method: dmp
  shake_method: replay           # the thesis replayed a demonstration (its section 5.1.4); or dmp, rhythmic, gmm
  bottle_pick_method: straight   # how the bottles and the glass are taken: straight (scripted moves) or the
  glass_pick_method: straight    # learned side pick (dmp, gmm, bc); see TAKE_SIDE
root:
  Sequence:
    name: pour the recipe
    children:
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: POUR_RECIPE, _autoremap: true, pick_method: "{bottle_pick_method}"}
      - SubTree: {ref: HOME}

subtrees:
  POUR_RECIPE:
    description: >
      Reads what the glass holds, pours each item of `recipe` over it (POUR_DRINK with the item's bottle,
      tilt, quantity and put_at: each pour is checked in the glass), then checks with the camera that
      every bottle still stands (taking one can knock another over).
    ports:
      recipe: {required: true}
      glass_at: {required: true}
      pour_method: {default: dmp}
      place_method: {default: dmp}
      pick_method: {default: straight}
    root:
      Sequence:
        name: pour the recipe and check
        children:
          - SubTree: {ref: LIQUID_IN_GLASS, glass_at: "{=}", quantity: null, out: "{glass_holds}"}
          - ForEach:
              items: "{recipe}"
              as: drink
              child:
                SubTree: {ref: POUR_DRINK, _autoremap: true, bottle: "{drink.bottle}", tilt: "{drink.tilt}", top_up: "{drink.top_up}", quantity: "{drink.quantity}", since: "{glass_holds}", holds: "{glass_holds}", put_at: "{drink.put_at}", put_view: "{drink.put_view}", view: "{drink.view}"}
          - ForEach:
              items: "{recipe}"
              as: drink
              child:
                SubTree: {ref: CHECK_STANDING, object: "{drink.bottle}", at: null, view: "{drink.put_view}"}
