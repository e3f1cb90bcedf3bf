description: >
  The thesis' learning method for each subtask of each task (its Table 5.6: PICK_AND_PLACE by GMM-GMR,
  COLLECT_OBJECTS by the DMP; Table 5.8: POUR_DRINK picks and places by GMM-GMR and pours by the DMP,
  PREPARE_MIXTURE picks, places and pours by the DMP and replays the SHAKE). The thesis took the bottles
  and the glass with its learned PICK: here the learned side pick (skills pick_side and pick_side_glass).
  The thesis has no rows for the HRC trees: theirs are pour_drink's and prepare_mixture's.
    bt-runtime run trees/pour_drink.yaml --preset thesis
    bt-runtime eval trees/pick_and_place.yaml trees/collect_objects.yaml --preset thesis
tasks:
  pick_and_place: {pick_method: gmm, place_method: gmm}
  collect_objects: {pick_method: dmp, place_method: dmp}
  pour_drink: {bottle_pick_method: gmm, place_method: gmm, pour_method: dmp}
  prepare_mixture: {bottle_pick_method: dmp, glass_pick_method: dmp, place_method: dmp, pour_method: dmp, shake_method: replay}
  pour_drink_hrc: {bottle_pick_method: gmm, pour_method: dmp}
  prepare_mixture_hrc: {bottle_pick_method: dmp, glass_pick_method: dmp, pour_method: dmp, shake_method: replay}
