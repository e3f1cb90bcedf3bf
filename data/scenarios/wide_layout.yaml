# The objects' placement boxes three times level 0's (a cube's half-size 5 cm -> 15 cm) and nothing else
# perturbed: the camera, its calibration and the physics as at level 0, so that a skill failing here fails
# on where the objects stand (the PICK demos close on cubes within x 0.29-0.41, y -0.33 to -0.21 m),
# not on where they are seen. Used by bench/corrections.py --skill pick.
level: 0
spread_pct: 200
