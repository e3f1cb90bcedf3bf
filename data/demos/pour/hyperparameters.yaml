# This skill's own hyperparameters, per method: its models are trained with them (skills/params.py).
# BC in the world frame: the pour tilts the bottle about one axis of the table and every demonstration
# heads the same way (within 14 deg), so turning each into its own heading frame only adds their small
# differences; in the heading frame BC's pour spilled a drop (prepare_mixture, level 0, seed 3003).
bc:
  frame: world
