version: 2
name: handover
description: >
  Subtrees of the handovers with a person (the thesis' section 4.7.4), for trees that include this file:
  BRING_TO_HUMAN (the arm holds an object out to the person, who works on it), GIVE_TO_HUMAN (the person
  takes it), POUR_WITH_HELP (take a closed bottle, have it opened, pour, give it back to be closed and put
  away) and SHAKE_AND_SERVE (have the held glass lidded, shake it and give it to the person). The handover pose is the
  cell's place `human`: in the simulated cell (0.30, 0.35, 0.36), the person at the table's left side, a side grasp's TCP (tool
  x up: a held bottle stands upright) approaching along yaw 105 deg, the way the drinks are taken, so
  nothing turns in the gripper on the way (turned towards a person on the right side, a bottle slid 12 mm
  in the fingers and, off by a 2 mm hand-eye error, then fell out during the pour). The bottles and the
  glass are taken as POUR_WITH_HELP's and SHAKE_AND_SERVE's `pick_method` says (TAKE_SIDE: straight moves
  by default, or the learned side pick). Run on its own it hands the glass to the person.
include: [common.yaml]
poses:
  handover: {place: human}   # the cell's handover spot (the simulated cell: its site `human`; a real cell: --places)
root:
  Sequence:
    name: hand the glass over
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: PICK_STRAIGHT, object: glass, view: glass, above: 0.08, back: -0.06, lift: 0.12, out: "{stood_at}"}
      - SubTree: {ref: GIVE_TO_HUMAN, object: glass, action: take, prompt: "Please take the glass", put_back: "{stood_at}"}
      - SubTree: {ref: HOME}

subtrees:
  BRING_TO_HUMAN:
    description: >
      Holds `object` out at the handover pose `at` and asks the person to do `action` to it while the arm
      holds it (`uncap`: they open it). Waits up to `timeout` s; a refusal or no answer is asked again,
      three asks in all (a busy person says no now and yes later); then the arm puts the object back
      where it stood (NOT_HANDED_OVER: `put_back`) and the subtree fails. A person who confirms but keeps
      the object (stands it down instead of leaving it in the gripper) fails it too, saying so, and the
      arm goes home empty.
    ports:
      object: {required: true}
      action: {required: true}   # a VERB the person does to `object`
      prompt: {required: true}
      put_back: {required: true}   # where `object` stood: TAKE_SIDE's grasp pose
      timeout: {default: 60}
      at: {default: handover}
    root:
      TryCatch:
        try:
          - IsHolding: {object: "{object}"}
          - MoveTo: {name: to the person, pose: "{at}"}
          - Retry:
              attempts: 3
              child:
                AskHuman: {prompt: "{prompt}", action: "{action}", object: "{object}", timeout: "{timeout}"}
          - Wait: {name: the fingers settle, seconds: 0.5}   # on what they hold, or shut on nothing if it was taken
          - Fallback:
              children:
                - IsHolding: {name: given back, object: "{object}"}
                - Sequence:
                    children:
                      - Log: {message: "{object} was not given back after: {prompt}", level: warning}
                      - Failure: {name: not given back}
        catch:
          Sequence:
            name: no help came
            children:
              - Log: {message: "no help with {object}: {prompt}"}
              - SubTree: {ref: NOT_HANDED_OVER, _autoremap: true}

  GIVE_TO_HUMAN:
    description: >
      Holds `object` out at the handover pose `at`, asks the person to take it (`action`: `take` keeps
      it, `put_away` closes it and stands it in their corner), lets go once they confirm, backs away,
      checks the gripper is empty and goes home. A refusal or no answer within `timeout` s is asked
      again, three asks in all; then the arm puts the object back where it stood (NOT_HANDED_OVER:
      `put_back`) and the subtree fails.
    ports:
      object: {required: true}
      action: {required: true}   # a VERB the person does to `object`
      prompt: {required: true}
      put_back: {required: true}   # where `object` stood: TAKE_SIDE's grasp pose
      timeout: {default: 60}
      at: {default: handover}
    root:
      TryCatch:
        try:
          - IsHolding: {object: "{object}"}
          - MoveTo: {name: to the person, pose: "{at}"}
          - Retry:
              attempts: 3
              child:
                AskHuman: {prompt: "{prompt}", action: "{action}", object: "{object}", timeout: "{timeout}"}
          - GripperOpen
          - MoveTo: {name: back away, pose: "{at}", tool_offset: [0.0, 0.0, -0.1]}
          - Inverter: {child: {IsHolding: {}}}
          - SubTree: {ref: HOME}
        catch:
          Sequence:
            name: not taken
            children:
              - Log: {message: "{object} not taken: {prompt}"}
              - SubTree: {ref: NOT_HANDED_OVER, _autoremap: true}

  NOT_HANDED_OVER:
    description: >
      After a handover that did not happen: backs away from the person (from `at`, along the approach)
      and, still holding `object`, puts it back where it stood (`put_back`, a side grasp's pose:
      PUT_STRAIGHT, straight down from `above` over it, let go `put` above it, back out along the approach
      by `back` and up), then goes home. The held object stays upright all the way: carried home tool down
      instead, an open bottle turned on its side and poured itself out. Without the object in hand it
      only goes home.
    ports:
      object: {required: true}
      at: {required: true}
      put_back: {required: true}
      above: {default: 0.27}
      put: {default: 0.015}
      back: {default: -0.06}
    root:
      Sequence:
        name: put it back
        children:
          - Fallback:
              children:
                - Sequence:
                    children:
                      - IsHolding: {object: "{object}"}
                      - MoveTo: {name: away from the person, pose: "{at}", tool_offset: [0.0, 0.0, -0.1]}
                      - SubTree: {ref: PUT_STRAIGHT, at: "{put_back}", put: [0.0, 0.0, "{put}"], above: "{=}", back: "{=}"}
                - Log: {message: "{object} not in hand: going home"}
          - SubTree: {ref: HOME}

  POUR_WITH_HELP:
    description: >
      Takes the closed `bottle` (TAKE_SIDE by `pick_method`, located from `view`), lifts it over the other bottle, has the
      person uncork it at the handover pose, comes back the same way and pours `quantity` into the glass
      (located beforehand: `glass_at`), putting the bottle back where it stood between pours and topping
      up at the tilts of `top_up` while the glass holds too little (POUR_AND_TOP_UP: the glass is read
      with the wrist camera looking down, which a held bottle would spill); then takes the bottle again
      and gives it back to the person, who corks it and puts it away, going there over its place (straight
      from the pour to the person, the held bottle swept the other bottle over: level 2, seed 3004). Every
      look at the bottle (to take it, to check it stands after a pour) is from `view`: bottle_a's is
      `drinks_side`, as the arm at the drinks' view reaches up to 12 mm into the corner of bottle_a's
      level-2 placement box nearest the glass, and it knocked over the bottle put back there (level 2, seed 4005).
    ports:
      bottle: {required: true}
      view: {default: drinks}   # LOOK's view the bottle is located and checked from
      glass_at: {required: true}
      quantity: {required: true}
      holds: {required: true}
      since: {default: 0}
      tilt: {default: 60}
      top_up: {default: []}
      pour_method: {default: dmp}
      place_method: {default: dmp}
      pick_method: {default: straight}
      timeout: {default: 60}
    root:
      Sequence:
        name: pour with help
        children:
          - SubTree: {ref: TAKE_SIDE, object: "{bottle}", method: "{pick_method}", view: "{=}", above: 0.2, lift: 0.13, out: "{stood_at}"}
          - MoveTo: {name: over the other bottle, pose: "{stood_at}", offset: [0.0, 0.0, 0.27]}
          - SubTree: {ref: BRING_TO_HUMAN, object: "{bottle}", action: uncap, prompt: "Please uncork the bottle", put_back: "{stood_at}", timeout: "{=}"}
          - MoveTo: {name: back over its place, pose: "{stood_at}", offset: [0.0, 0.0, 0.27]}
          - SubTree: {ref: POUR_AND_TOP_UP, _autoremap: true, put_spot: "{stood_at}", put_view: "{view}"}
          - SubTree: {ref: TAKE_SIDE, object: "{bottle}", method: "{pick_method}", view: "{=}", above: 0.2, lift: 0.13, out: "{taken_at}"}
          - MoveTo: {name: up over its place, pose: "{taken_at}", offset: [0.0, 0.0, 0.27]}
          - SubTree: {ref: GIVE_TO_HUMAN, object: "{bottle}", action: put_away, prompt: "Please cork the bottle and put it away", put_back: "{taken_at}", timeout: "{=}"}

  SHAKE_AND_SERVE:
    description: >
      The thesis' end of PREPARE_MIXTURE_HRC: takes the open glass (TAKE_SIDE by `pick_method`), brings it
      to the person, who puts the lid on while the arm holds it (BRING_TO_HUMAN), comes back over its
      place and on to where the shake starts (`shake_start`), shakes it (by `method`: a demonstration replayed, as the thesis did, or a learned one;
      not beside the person) and gives the glass to the person.
    ports:
      duration_scale: {default: 1.0}
      method: {default: replay}
      pick_method: {default: straight}
      timeout: {default: 60}
    root:
      Sequence:
        name: shake and serve
        children:
          - SubTree: {ref: TAKE_SIDE, object: glass, method: "{pick_method}", view: glass, above: 0.08, back: -0.06, lift: 0.12, out: "{stood_at}"}
          - SubTree: {ref: BRING_TO_HUMAN, object: glass, action: cap, prompt: "Please put the lid on the glass", put_back: "{stood_at}", timeout: "{=}"}
          - MoveTo: {name: back over its place, pose: "{stood_at}", offset: [0.0, 0.0, 0.12]}
          - MoveTo: {name: to where the shake starts, pose: shake_start}
          - Skill: {name: shake, skill: shake, method: "{method}", duration_scale: "{duration_scale}"}
          - SubTree: {ref: GIVE_TO_HUMAN, object: glass, action: take, prompt: "Please take the glass", put_back: "{stood_at}", timeout: "{=}"}
