# One cell of the wide layout (wide_layout.yaml: the objects' placement boxes three times level 0's),
# the one seed 3009 draws, in every trial: the red cube at y -0.059 m, 15 cm beyond the PICK demos' goals
# (they close on cubes within x 0.29-0.41, y -0.33 to -0.21 m). The camera, its calibration, the detector's
# noise and the physics are drawn per trial as at level 1, so the trials differ in what the robot sees and
# how the objects slide, not in where they stand. Used by bench/corrections.py --skill pick_cell.
level: 1
spread_pct: 200
layout_seed: 3009
