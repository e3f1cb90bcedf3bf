# The thesis' task results on the real arm, typed in from its Tables 5.5 and 5.7 (N_exp experiments,
# TSR and the SSR of each subtask, as fractions), for `bt-runtime eval-thesis`.
pick_and_place: {table: "5.5", n_exp: 5, tsr: 1.0, ssr: {pick: 1.0, place: 1.0}}
collect_objects: {table: "5.5", n_exp: 15, tsr: 0.733, ssr: {pick: 0.733, place: 1.0}}
pour_drink: {table: "5.7", n_exp: 10, tsr: 0.9, ssr: {pick: 1.0, place: 0.9, pour: 0.9}}
prepare_mixture: {table: "5.7", n_exp: 10, tsr: 0.8, ssr: {pick: 1.0, place: 1.0, pour: 0.8}}
