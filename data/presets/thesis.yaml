# The learning method of each skill as the thesis chose them (its Tables 5.6 and 5.8), for any task tree:
#   bt-runtime run trees/prepare_mixture.yaml --set @data/presets/thesis.yaml
#   bt-runtime eval trees/pick_and_place.yaml --set @data/presets/thesis.yaml
# SHAKE by replay is the thesis' stated choice; PICK by BC, POUR by GMM-GMR and PLACE by the DMP are
# to be checked against those tables. Keys a tree does not use are ignored. The thesis took the
# bottles and the glass with its learned PICK too: here the learned side pick by BC (TAKE_SIDE; the glass
# by skill pick_side_glass, demonstrated on the glass alone), in the HRC trees' handovers as well.
pick_method: bc
bottle_pick_method: bc
glass_pick_method: bc
place_method: dmp
pour_method: gmm
shake_method: replay
