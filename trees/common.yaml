version: 2
name: common
description: >
  Named poses and the subtrees shared by the task trees (include: [common.yaml]): HOME, LOOK, LOCATE, PICK, GIVE_UP,
  LOCATE_GLASS, LOOK_INTO_GLASS, LIQUID_IN_GLASS, LOCATE_TARGET, PLACE, PICK_STRAIGHT, LOCATE_SIDE, PICK_SIDE,
  TAKE_SIDE, POUR, POUR_DRINK, POUR_AND_PUT, CHECK_STANDING, SHAKE, ASK.
  Run on its own it surveys the table and reports the objects it sees.
poses:  # the tool in the base frame: position in m; rpy_deg: the xArm's roll, pitch, yaw (degrees, extrinsic x-y-z)
  home:             {position: [0.369, 0.0, 0.197],    rpy_deg: [180, 0, 0]}     # the rest pose, tool down
  high:             {position: [0.40, 0.0, 0.32],      rpy_deg: [180, 0, 0]}     # over the table, clear of every object
  # the camera is 70 mm off the tool axis, so the views are turned for the wrist's sake: no two of them are a
  # half turn apart (tests/tasks/test_tree_poses.py), where the driver and the controller could turn opposite ways
  look_cubes:       {position: [0.36, -0.36, 0.40],    rpy_deg: [180, 0, 90]}
  look_table:       {position: [0.25, 0.10, 0.42],     rpy_deg: [150, 0, 90]}
  look_drinks:      {position: [0.372, 0.029, 0.17],   rpy_deg: [-115, 0, 45]}
  look_glass:       {position: [0.347, -0.024, 0.204], rpy_deg: [-130, 0, -30]}
  look_drinks_side: {position: [0.23, -0.089, 0.231],  rpy_deg: [-130, 0, 0]}
  look_aside:       {position: [0.20, -0.20, 0.231],   rpy_deg: [-130, 0, 0]}    # a bottle put aside (pose aside), from the cubes' side
  # where a used bottle is put aside: a bottle held from the side (approach yaw 105 deg) standing on the
  # table, clear of the path from the other bottle's place to the pour's start and of the wrist behind it as it is taken
  aside:            {position: [0.20, 0.0, 0.09],      orientation: [0.4305, 0.561, 0.4305, -0.561]}
  # where the replayed shake demonstration (data/demos/shake, the first) starts, the glass held from the side:
  # SHAKE moves there before the skill, so the skill is the shake alone (the judge measures the glass while
  # it runs); left to the skill, its own move to this start came first, and from a glass standing far from
  # it at level 2 that move's start dominated the shake's measured oscillation (seed 4000: 1.92 Hz for 2.30)
  shake_start:      {position: [0.491, 0.0785, 0.181], orientation: [0.5254, 0.4734, 0.5252, -0.4732]}
root:
  Sequence:
    name: survey
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: LOOK, view: cubes}
      - DetectObjects: {name: cubes, out: "{cubes}"}
      - SubTree: {ref: LOOK, view: table}
      - DetectObjects: {name: table, out: "{table}"}
      - Log: {message: "cubes: {cubes}; on the table: {table}"}
      - SubTree: {ref: HOME}

subtrees:
  HOME:
    description: >
      The rest pose, tool down above the middle of the table; where the scene check refuses it (a located
      object under it), the same pose `raise` higher: at level 2 a bottle can stand under HOME, its cap 2.2 mm
      from the open fingers (seed 4005), and a pick starts from either (the learned picks start where the arm is).
    ports:
      raise: {default: 0.06}   # m: the fingertips clear a 200 mm bottle under HOME by 5 cm
    root:
      Fallback:
        name: home or above it
        children:
          - MoveTo: {name: home, pose: home}
          - MoveTo: {name: above home, pose: home, offset: [0.0, 0.0, "{raise}"]}

  LOOK:
    description: >
      Moves the wrist camera to a survey pose: `cubes`, `drinks` (the bottles' side tags, from the
      glass's side), `drinks_side` (the same from the cubes' side: bottle_a when bottle_b hides it),
      `aside` (a bottle put aside), `glass` (its side tags, from the tray's side) or `table` (the tray,
      the basket and the glass).
    ports:
      view: {required: true, choices: [cubes, drinks, drinks_side, aside, glass, table]}
    root:
      Switch:
        variable: "{view}"
        cases:
          cubes:       {MoveTo: {name: look at the cubes, pose: look_cubes}}
          drinks:      {MoveTo: {name: look at the drinks, pose: look_drinks}}
          drinks_side: {MoveTo: {name: look at the drinks from the side, pose: look_drinks_side}}
          aside:       {MoveTo: {name: look at the bottle put aside, pose: look_aside}}
          glass:       {MoveTo: {name: look at the glass, pose: look_glass}}
          table:       {MoveTo: {name: look at the table, pose: look_table}}

  LOCATE:
    description: >
      Looks from each of `views` in turn (LOOK) until `object` is located (LocateObject: the pose that
      grasps it the way `grasp` says, `on_table`, along `approach` for a side grasp) and writes that pose
      to `out`; fails when no view shows it. The one look-then-locate of the trees.
    ports:
      object: {required: true}
      views: {required: true}   # a list of LOOK's views, the first tried first
      out: {required: true}
      grasp: {default: top}
      on_table: {default: false}
      approach: {default: 105}
    root:
      ForEach:
        name: look until located
        items: "{views}"
        as: view
        until: success
        child:
          Sequence:
            children:
              - SubTree: {ref: LOOK, view: "{=}"}
              - LocateObject: {object: "{object}", out: "{out}", grasp: "{grasp}", on_table: "{on_table}", approach: "{approach}"}

  PICK:
    description: >
      Looks (from `view`, else from the table view), locates the object, runs the learned pick (the gripper closes at the located grasp pose)
      and checks the gripper holds it; a miss is re-detected and retried, then given up safely (gripper
      open, arm home, failure).
    ports:
      object: {required: true}
      method: {default: dmp}
      view: {default: cubes}
      grasp: {default: top}
      on_table: {default: false}
    root:
      TryCatch:
        name: pick or give up
        try:
          - Retry:
              attempts: 3
              child:
                Sequence:
                  name: pick
                  children:
                    - GripperOpen
                    # then the table view: a cube that fell beside the basket is out of the cube view
                    - SubTree: {ref: LOCATE, _autoremap: true, views: ["{view}", table], out: "{at}"}
                    - SubTree: {ref: HOME}
                    - Skill: {skill: pick, method: "{method}", goal: "{at}", object: "{object}"}
                    - IsHolding: {object: "{object}"}
        catch: {SubTree: {ref: GIVE_UP}}

  GIVE_UP:
    description: Gives a failed pick up safely; its TryCatch then fails with the pick's cause.
    root:
      Sequence:
        name: give up the pick
        children:
          - GripperOpen
          - SubTree: {ref: HOME}

  LOCATE_GLASS:
    description: >
      Locates the glass's position from its own view, or the table's if it is hidden; its height from
      the glossary (it stands on the table): the pour passes the held bottle 1 to 2 cm over the rim,
      and a tag's height on the round glass was 7 mm low at level 2 (seed 3007: the bottle pushed the
      glass over).
    ports:
      out: {required: true}
    root:
      SubTree: {ref: LOCATE, name: locate the glass, object: glass, views: [glass, table], grasp: position, on_table: true, out: "{=}"}

  LOOK_INTO_GLASS:
    description: >
      Checks that the glass still stands at `glass_at` (CHECK_STANDING from its view: a level read in a
      glass lying on its side is its wall, 64 mm up), then puts the wrist camera over it, looking down
      its axis, coming by `high`; trees leave by `high` too: the views they take next were made for
      moves from elsewhere, and straight from over the glass the wrist swept a bottle standing near the
      drinks' view (level 2, seed 3002).
    ports:
      glass_at: {required: true}
    root:
      Sequence:
        name: look into the glass
        children:
          - SubTree: {ref: CHECK_STANDING, object: glass, at: "{glass_at}", view: glass}
          # by `high`, not HOME: at level 2 a bottle can stand under HOME, and the move there from the
          # glass's view knocked it over (seed 3002). Tool down, its x axis along the base's: the camera is 7 cm along it
          - MoveTo: {name: high, pose: high}
          - MoveTo: {name: over the glass, pose: "{glass_at}", offset: [-0.07, 0.0, 0.25]}

  LIQUID_IN_GLASS:
    description: >
      Looks into the open glass (standing at `glass_at`) from above and reads what it holds with the
      depth camera (LiquidLevel); writes it to `out` and, given `quantity`, checks that this much was
      poured since it held `since`, else fails naming both.
    ports:
      glass_at: {required: true}
      out: {required: true}
      quantity: {required: true}   # null: only read
      since: {default: 0}
    root:
      Sequence:
        name: read the glass
        children:
          - SubTree: {ref: LOOK_INTO_GLASS, glass_at: "{=}"}
          - LiquidLevel: {container: glass, at: "{glass_at}", quantity: "{quantity}", since: "{since}", out: "{out}"}
          - MoveTo: {name: up from the glass, pose: high}

  LOCATE_TARGET:
    description: >
      Locates a place target (tray, basket) from the table view and writes its position to `out`; done
      before picking, because a held object hides part of the wrist camera's view.
    ports:
      target: {required: true}
      out: {required: true}
    root:
      SubTree: {ref: LOCATE, name: locate the target, object: "{target}", views: [table], grasp: position, out: "{=}"}

  PLACE:
    description: >
      Runs the learned place so that the gripper opens at `spot` (a target's position from
      LOCATE_TARGET) plus `offset` (base frame, m) and checks that the gripper let go.
    ports:
      spot: {required: true}
      offset: {default: [0.0, 0.0, 0.03]}
      method: {default: dmp}
    root:
      Sequence:
        name: place
        children:
          - Skill: {skill: place, method: "{method}", goal: "{spot}", offset: "{offset}"}
          - Inverter: {child: {IsHolding: {}}}

  PUT_STRAIGHT:
    description: >
      Puts the object held from the side down at `at` (a side grasp's pose) with straight moves: over it
      by `above`, down to `at` moved by `put` (m, base frame: the gripper opens this far above the
      table), open, back out along the approach by `back` and up. The held object stays upright all the way.
    ports:
      at: {required: true}
      put: {default: [0.0, 0.0, 0.015]}
      above: {default: 0.27}
      back: {default: -0.06}
    root:
      Sequence:
        name: put it down straight
        children:
          - MoveTo: {name: over its place, pose: "{at}", offset: [0.0, 0.0, "{above}"]}
          - MoveTo: {name: down to its place, pose: "{at}", offset: "{put}", speed: 0.1}
          - GripperOpen
          - MoveTo: {name: out of the grasp, pose: "{at}", offset: "{put}", tool_offset: [0.0, 0.0, "{back}"], speed: 0.1}
          - MoveTo: {name: up from it, pose: "{at}", offset: [0.0, 0.0, 0.2], tool_offset: [0.0, 0.0, "{back}"]}

  POUR:
    description: >
      Runs the learned pour over `glass_at` (the glass's position): it ends 15 cm over the glass (the
      demonstrated end, moved 2.5 cm against the jet), starts where the demonstrations started
      relative to their end (`relative_start`; for a glass near the robot, where the motion first is
      at x 0.28 or more, clear of the spot `aside`: the held bottle is first moved there), so that
      every method tips the bottle where it was shown to, and tips
      it at most `tilt` degrees, which sets how much flows out.
    ports:
      glass_at: {required: true}
      tilt: {default: 60}
      hold: {default: 1.0}
      method: {default: dmp}
    root:
      Skill:
        name: pour
        skill: pour
        method: "{method}"
        goal: "{glass_at}"
        relative_start: true
        start_min: [0.28, null, null]   # the wrist clear of bottle_a put aside (at x 0.236 it knocked it over)
        offset: [-0.025, -0.003, 0.15]
        anchor: end
        max_tilt: "{tilt}"
        hold: "{hold}"

  POUR_DRINK:
    description: >
      Takes `bottle` (from the side: TAKE_SIDE by `pick_method`) and pours `quantity` into the glass
      (located beforehand: `glass_at`) from it, putting the bottle down at `put_at` (a pose; `back`: where
      it stood) between pours (POUR_AND_TOP_UP).
    ports:
      bottle: {required: true}
      glass_at: {required: true}
      quantity: {required: true}
      holds: {required: true}
      since: {default: 0}
      tilt: {default: 60}
      top_up: {default: []}
      put_at: {default: back}
      put: {default: [0.0, 0.0, 0.015]}
      put_view: {default: drinks}
      view: {default: drinks}   # LOOK's view the bottle is located from at its place (bottle_a: drinks_side, POUR_WITH_HELP)
      pour_method: {default: dmp}
      place_method: {default: dmp}
      pick_method: {default: straight}
    root:
      Sequence:
        name: pour a drink
        children:
          - SubTree: {ref: TAKE_SIDE, object: "{bottle}", method: "{pick_method}", view: "{=}", above: 0.2, lift: 0.13, out: "{stood_at}"}
          - Switch:
              name: where it goes
              variable: "{put_at}"
              cases:   # `aside` spelled out as well: BT.CPP's Switch (the XML export) takes 2 to 6 cases
                back: {SetBlackboard: {key: put_spot, value: "{stood_at}"}}
                aside: {SetBlackboard: {key: put_spot, value: aside}}
              default: {SetBlackboard: {key: put_spot, value: "{put_at}"}}
          - SubTree: {ref: POUR_AND_TOP_UP, _autoremap: true}

  POUR_AND_TOP_UP:
    description: >
      Pours the held `bottle` `tilt` degrees' worth over the glass at `glass_at`, puts it down at
      `put_spot` and checks that it stands there (POUR_AND_PUT); then looks into the glass, which held
      `since`, and checks that `quantity` was poured (LiquidLevel, which writes what the glass holds to
      `holds`). A tilt pours the quantity only from a full bottle: while too little was poured, it
      takes the bottle again (from `put_view` first) and pours at the next tilt of `top_up` (each a
      little more than the last). Too much, or too little once `top_up` is spent, fails naming both.
      After each pour it looks for liquid on the table round the glass (NothingSpilt): a pour that
      spilt fails, naming the spilt and the poured volumes, and is not poured again.
    ports:
      bottle: {required: true}
      glass_at: {required: true}
      quantity: {required: true}
      holds: {required: true}
      since: {default: 0}
      tilt: {default: 60}
      top_up: {default: []}
      put_spot: {required: true}
      put: {default: [0.0, 0.0, 0.015]}
      put_view: {default: drinks}
      pour_method: {default: dmp}
      place_method: {default: dmp}
      pick_method: {default: straight}
    root:
      Sequence:
        name: pour and top up
        children:
          - SetBlackboard: {key: before, value: "{since}"}   # `holds` may name the same entry as `since`
          - SubTree: {ref: POUR_AND_PUT, _autoremap: true}
          - SubTree: {ref: LOOK_INTO_GLASS, glass_at: "{=}"}
          # a pour that spilt is not poured again (more would go the same way): the tree fails naming it
          - NothingSpilt: {name: nothing spilt, at: "{glass_at}", since: "{before}"}
          - ForEach:
              items: "{top_up}"
              as: more
              child:
                Fallback:
                  name: enough, or pour more
                  children:
                    # not read (the reason is the last check's), or enough, or too much: no more poured
                    - Inverter: {child: {LiquidLevel: {name: too little, at: "{glass_at}", quantity: "{quantity}", since: "{before}", short: true}}}
                    - Sequence:
                        name: pour more
                        children:
                          - MoveTo: {name: up from the glass, pose: high}
                          - SubTree: {ref: TAKE_SIDE, object: "{bottle}", method: "{pick_method}", view: "{put_view}", above: 0.2, lift: 0.13, out: "{taken_at}"}
                          - SubTree: {ref: POUR_AND_PUT, _autoremap: true, tilt: "{more}"}
                          - SubTree: {ref: LOOK_INTO_GLASS, glass_at: "{=}"}
                          - NothingSpilt: {name: nothing spilt, at: "{glass_at}", since: "{before}"}
          - LiquidLevel: {name: poured, at: "{glass_at}", quantity: "{quantity}", since: "{before}", out: "{holds}"}
          - MoveTo: {name: up from the glass, pose: high}

  POUR_AND_PUT:
    description: >
      Pours the held `bottle` `tilt` degrees' worth over the glass at `glass_at` (POUR), puts it down at
      `put_spot` moved by `put` (m, base frame: the gripper opens this far above the table; by the learned
      place, else, if that fails with the bottle in hand, PUT_STRAIGHT) and checks
      with the camera (from `put_view` first) that it stands there (CHECK_STANDING).
    ports:
      bottle: {required: true}
      glass_at: {required: true}
      tilt: {required: true}
      put_spot: {required: true}
      put: {required: true}
      put_view: {required: true}
      pour_method: {required: true}
      place_method: {required: true}
    root:
      Sequence:
        name: pour and put down
        children:
          - SubTree: {ref: POUR, _autoremap: true, method: "{pour_method}"}
          - Fallback:
              name: put the bottle down
              children:
                - SubTree: {ref: PLACE, spot: "{put_spot}", method: "{place_method}", offset: "{put}"}
                # the learned place refused (the motion check: at level 2, seed 4008, it swept the held
                # bottle 2.4 mm past the other), the bottle still in hand: straight down from over its spot
                - Sequence:
                    children:
                      - IsHolding: {object: "{bottle}"}
                      - Log: {message: "the learned place of {bottle} failed: putting it down with straight moves"}
                      - SubTree: {ref: PUT_STRAIGHT, at: "{put_spot}", put: "{=}"}
                # it let the bottle go and its way out was refused (level 2, seed 4005: the way back passed
                # the gripper 2.9 mm from bottle_a put aside): out straight up (the next move), and the
                # camera checks that the bottle stands at its spot
                - Sequence:
                    children:
                      - Inverter: {child: {IsHolding: {}}}
                      - Log: {message: "the learned place's way out from {bottle} was refused: leaving it straight up"}
          - MoveTo: {name: clear the bottle, pose: "{put_spot}", offset: "{put}", tool_offset: [0.2, 0.0, 0.0]}
          - SubTree: {ref: CHECK_STANDING, object: "{bottle}", at: "{put_spot}", offset: "{put}", view: "{put_view}"}

  CHECK_STANDING:
    description: >
      Looks at `object` (a bottle or the glass: tags on its sides) from `view`, else from the drinks'
      side view, and checks that
      its tags show it upright (tilted at most `upright` degrees) and, given `at` (a pose, moved by
      `offset`), within `tolerance` (m, horizontally) of it (`at: null`: anywhere); fails naming how it
      was seen, or why not.
    ports:
      object: {required: true}
      at: {required: true}
      offset: {default: [0.0, 0.0, 0.0]}
      tolerance: {default: 0.04}
      upright: {default: 15}
      view: {default: drinks}
    root:
      ForEach:   # LOCATE's idiom, with ObjectAt for LocateObject
        name: seen standing
        items: ["{view}", drinks_side]
        as: seen_from
        until: success
        child:
          Sequence:
            children:
              - SubTree: {ref: LOOK, view: "{seen_from}"}
              - ObjectAt: {object: "{object}", at: "{at}", offset: "{offset}", tolerance: "{tolerance}", upright: "{upright}"}

  PICK_STRAIGHT:
    description: >
      Takes a tall object from the side (approach direction `approach`, degrees of yaw: 105 is how the
      pour was demonstrated) with straight moves from a high waypoint: to `above` over and `back`
      behind the grasp pose (along the approach), in, close, up by `lift`. For the drinks, where the learned
      pick (demonstrated on cubes, from the rest pose) would sweep low past the other bottle and the
      open fingers clear the glass's lid by 4.5 mm a side. A miss is re-detected and retried, then
      given up safely. TAKE_SIDE's `straight` choice; PICK_SIDE is the learned one.
    ports:
      object: {required: true}
      view: {default: drinks}
      above: {default: 0.0}
      back: {default: 0.0}
      lift: {default: 0.2}
      approach: {default: 105}
      out: {required: true}
    root:
      TryCatch:
        name: take it or give up
        try:
          - Retry:
              attempts: 3
              child:
                Sequence:
                  name: take it
                  children:
                    - GripperOpen
                    - SubTree: {ref: LOCATE_SIDE, _autoremap: true, out: "{at}"}
                    - SetBlackboard: {key: out, value: "{at}"}
                    - MoveTo: {name: high, pose: high}
                    - MoveTo: {name: before it, pose: "{at}", offset: [0.0, 0.0, "{above}"], tool_offset: [0.0, 0.0, "{back}"]}
                    - MoveTo: {name: at it, pose: "{at}", speed: 0.1}
                    - GripperClose: {object: "{object}"}
                    - IsHolding: {object: "{object}"}
                    - MoveTo: {name: lift it, pose: "{at}", offset: [0.0, 0.0, "{lift}"], speed: 0.1}
        catch: {SubTree: {ref: GIVE_UP}}

  LOCATE_SIDE:
    description: >
      Locates a tall object standing on the table (a bottle, the glass) from `view`, else from the drinks'
      side view, and writes to `out` the pose that grasps it from the side along `approach` (yaw, degrees).
    ports:
      object: {required: true}
      view: {default: drinks}
      approach: {default: 105}
      out: {required: true}
    root:
      SubTree: {ref: LOCATE, name: locate it, _autoremap: true, views: ["{view}", drinks_side], grasp: side, on_table: true}

  PICK_SIDE:
    description: >
      Takes a tall object from the side with the learned side pick (by `method`, demonstrated from the
      pose `high`: over the grasp, down onto it with the fingers astride, close, lift; the glass by skill
      `pick_side_glass`, demonstrated on the glass alone, the bottles by `pick_side`): locates it
      (LOCATE_SIDE), goes to `high`, runs the skill so that the gripper closes at the located grasp pose
      and checks it holds it; writes that pose to `out`. A miss is re-detected and retried, then given
      up safely.
    ports:
      object: {required: true}
      method: {default: dmp}
      view: {default: drinks}
      approach: {default: 105}
      out: {required: true}
    root:
      TryCatch:
        name: pick it from the side or give up
        try:
          - Retry:
              attempts: 3
              child:
                Sequence:
                  name: pick it from the side
                  children:
                    - GripperOpen
                    - SubTree: {ref: LOCATE_SIDE, _autoremap: true, out: "{at}"}
                    - SetBlackboard: {key: out, value: "{at}"}
                    - MoveTo: {name: high, pose: high}
                    - Switch:
                        variable: "{object}"
                        cases:   # BC learns no skill of both: the bottles lie behind `high`, the glass before it
                          glass: {Skill: {skill: pick_side_glass, method: "{method}", goal: "{at}", object: glass}}
                          bottle_a: {Skill: {skill: pick_side, method: "{method}", goal: "{at}", object: bottle_a}}
                        default: {Skill: {skill: pick_side, method: "{method}", goal: "{at}", object: "{object}"}}
                    - IsHolding: {object: "{object}"}
        catch: {SubTree: {ref: GIVE_UP}}

  TAKE_SIDE:
    description: >
      Takes a tall object from the side the way `method` says: `straight` (PICK_STRAIGHT, with `above`,
      `back` and `lift`) or the learned side pick by `dmp`, `gmm` or `bc` (PICK_SIDE; the skill's own
      approach and lift). Writes the grasp pose to `out`.
    ports:
      object: {required: true}
      method: {default: straight, choices: [straight, dmp, gmm, bc]}
      view: {default: drinks}
      above: {default: 0.0}
      back: {default: 0.0}
      lift: {default: 0.2}
      out: {required: true}
    root:
      Switch:
        variable: "{method}"
        cases:   # `dmp` spelled out as well: BT.CPP's Switch (the XML export) takes 2 to 6 cases
          straight: {SubTree: {ref: PICK_STRAIGHT, _autoremap: true}}
          dmp: {SubTree: {ref: PICK_SIDE, _autoremap: true, method: dmp}}
        default: {SubTree: {ref: PICK_SIDE, _autoremap: true}}

  SHAKE:
    description: >
      Takes the (lidded) glass (TAKE_SIDE by `pick_method`), moves it to where the shake starts
      (`shake_start`) and runs the shake there (by
      `method`: a demonstration replayed, as the thesis did, or a learned one; `duration_scale` stretches
      it), sets the glass down where it stood and backs away.
    ports:
      duration_scale: {default: 1.0}
      method: {default: replay}
      pick_method: {default: straight}
    root:
      Sequence:
        name: shake
        children:
          - SubTree: {ref: TAKE_SIDE, object: glass, method: "{pick_method}", view: glass, above: 0.08, back: -0.06, lift: 0.12, out: "{stood_at}"}
          - MoveTo: {name: to where the shake starts, pose: shake_start}
          - Skill: {name: shake, skill: shake, method: "{method}", duration_scale: "{duration_scale}"}
          - MoveTo: {name: above its place, pose: "{stood_at}", offset: [0.0, 0.0, 0.12]}
          - MoveTo: {name: set it down, pose: "{stood_at}", offset: [0.0, 0.0, 0.005], speed: 0.05}
          - GripperOpen
          - MoveTo: {name: back away, pose: "{stood_at}", offset: [0.0, 0.0, 0.08], tool_offset: [0.0, 0.0, -0.06]}
          - Inverter: {child: {IsHolding: {}}}

  ASK:
    description: >
      Asks the person to do `action` (uncap:<container>, cap:<container>, take:<object>) and waits up to
      `timeout` s; a refusal or no answer is asked again, three asks in all (as at a handover); then
      the arm goes home and the task fails (safe branch).
    ports:
      prompt: {required: true}
      action: {required: true}
      timeout: {default: 60}
    root:
      TryCatch:
        name: ask or stop safely
        try:
          - Retry:
              attempts: 3
              child:
                AskHuman: {prompt: "{prompt}", action: "{action}", timeout: "{timeout}"}
        catch:
          Sequence:
            name: no help came
            children:
              - Log: {message: "no answer to: {prompt}"}
              - SubTree: {ref: HOME}
