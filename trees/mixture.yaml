version: 1
name: mixture
description: >
  What prepare_mixture and prepare_mixture_hrc share: the recipe, the methods and POUR_RECIPE. Each recipe
  item gives the bottle, the quantity (drops) and the tilt that pours it from a full bottle (see
  docs/tasks.md for the measured tilt-to-quantity table). Run on its own it pours the recipe from open
  bottles into the open glass.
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
root:
  Sequence:
    name: pour the recipe
    children:
      - SceneSetup: {uncap: [bottle_a, bottle_b, glass]}
      - SubTree: {ref: LOCATE_GLASS, out: "{glass_at}"}
      - SubTree: {ref: POUR_RECIPE, recipe: "{recipe}", glass_at: "{glass_at}", pour_method: "{pour_method}", place_method: "{place_method}"}
      - SubTree: {ref: HOME}

subtrees:
  POUR_RECIPE:
    description: Pours each item of `recipe` over the glass (POUR_DRINK with the item's bottle, tilt and put).
    ports:
      recipe: {required: true}
      glass_at: {required: true}
      pour_method: {default: dmp}
      place_method: {default: dmp}
    root:
      ForEach:
        items: "{recipe}"
        as: drink
        child:
          SubTree: {ref: POUR_DRINK, bottle: "{drink.bottle}", glass_at: "{glass_at}", tilt: "{drink.tilt}", put: "{drink.put}", pour_method: "{pour_method}", place_method: "{place_method}"}
