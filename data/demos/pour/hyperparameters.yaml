# This skill's own hyperparameters, per method: its models are trained with them (skills/params.py).
# BC in the world frame: the pour tilts the bottle about one axis of the table and every demonstration
# heads the same way (within 14 deg), so turning each into its own heading frame only adds their small
# differences; in the heading frame BC's pour spilled a drop (prepare_mixture, level 0, seed 3003).
# BC's line "demos": the demonstrations carry the bottle to the glass in their first third and tip it
# there; along a minimum-jerk line over the whole pour BC tipped the bottle 30 mm (leave-one-out mean)
# from where the held-out demonstration did, and spilled a drop (prepare_mixture, level 1, seed 3003).
bc:
  frame: world
  line: demos
