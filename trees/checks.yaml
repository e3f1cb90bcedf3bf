version: 2
name: checks
description: >
  Subtrees that plan a place and check its outcome with the camera, as on a real table (include:
  [common.yaml, checks.yaml]): FIND_SPOT, CHECK_PLACED, PICK_PLACE_CHECKED.
  Run on its own it looks at the tray and logs where a cube would go.
include: [common.yaml]
root:
  Sequence:
    name: where would a cube go
    children:
      - SubTree: {ref: FIND_SPOT, target: tray, object: red_cube, out: "{spot}"}
      - Log: {message: "red_cube would go to {spot}"}
      - SubTree: {ref: HOME}

subtrees:
  FIND_SPOT:
    description: >
      From the table view (or, when `target` is not seen from there, from `other_view`: a tray moved
      towards the cubes lies at the table view's edge), locates `target` and what already stands on it,
      and writes a free spot for `object` to `out` (packed from a corner of the target's place area);
      done before the pick, because a held object hides part of the wrist camera's view. Fails when
      nothing more fits.
    ports:
      target: {required: true}
      object: {required: true}
      out: {required: true}
      other_view: {default: cubes}
    root:
      Sequence:
        name: find a spot
        children:
          - Fallback:
              name: a view of the target   # remembers: the table view is not moved back to while the other view's move runs
              children:
                - Sequence:
                    name: from the table view
                    children:
                      - SubTree: {ref: LOOK, view: table}
                      - LocateObject: {object: "{target}", grasp: position, out: "{target_seen}", settle: 1.0}
                - SubTree: {ref: LOOK, view: "{other_view}"}
          - FreeSpot: {target: "{target}", object: "{object}", out: "{out}", settle: 1.0}

  CHECK_PLACED:
    description: >
      Looks down at `at` from 25 cm above it, the tool as it is (the wrist camera, 7 cm ahead of the tool, over it:
      the table view can miss a spot in a corner of the target), from 16 cm where that is out of reach, else
      from the table view, and checks that `object` is seen within
      `tolerance` (m, horizontally) of it, or else anywhere inside `target`'s place area (a cube that slid
      against the basket's wall is in the basket all the same: picking it again from the cubes fails), or
      else in the place area as seen from the table view (a cube that landed upside down shows no tag from above);
      fails naming where it was seen, or why it was not.
    ports:
      object: {required: true}
      at: {required: true}
      target: {required: true}
      tolerance: {default: 0.04}   # m: a cube may slide 3 cm on landing; spots lie 8 cm or more apart
    root:
      Sequence:
        name: check the place
        children:
          - Fallback:
              name: a view of the spot   # remembers: the views out of reach are not planned again on every tick of the one moving
              children:   # a spot far out is out of reach from above: lower, then the table view
                - MoveTo: {name: look down at the spot, pose: "{at}", tool_offset: [-0.07, 0.0, -0.25]}
                - MoveTo: {name: look down at the spot from lower, pose: "{at}", tool_offset: [-0.07, 0.0, -0.16]}
                - SubTree: {ref: LOOK, view: table}
          - Fallback:
              name: where it landed
              children:
                - ObjectAt: {object: "{object}", at: "{at}", tolerance: "{tolerance}"}
                - ObjectIn: {object: "{object}", target: "{target}"}
                - Sequence:
                    name: from the side
                    children:   # a cube upside down shows no tag from above (its bottom has none)
                      - SubTree: {ref: LOOK, view: table}
                      - ObjectIn: {object: "{object}", target: "{target}"}

  PICK_PLACE_CHECKED:
    description: >
      Finds a free spot for `object` on `target`, picks the object, carries it over the table at `high`
      (from the cubes to the basket at 15 cm, below the bottles' tops, a carry swept a bottle off the table)
      and on to where the place demonstrations start relative to where their gripper opens (the Skill's
      `relative_start`: every learner then re-targets the place by a translation; from `high` itself BC
      and GMM-GMR came down aslant onto a spot they were not shown, BC below the table), places it there
      (the gripper opens `offset` above the spot) and checks with the
      camera that it landed there; a failed attempt is tried once more from the start (a new spot, a new
      look for the object; the pick left out when the object is still in hand), then fails with its cause.
    ports:
      object: {required: true}
      target: {required: true}
      pick_method: {default: dmp}
      place_method: {default: dmp}
      offset: {default: [0.0, 0.0, 0.03]}
    root:
      Retry:
        attempts: 2
        child:
          Sequence:
            name: pick, place and check
            children:
              - SubTree: {ref: FIND_SPOT, _autoremap: true, out: "{spot}"}
              - Fallback:
                  name: have it in hand
                  children:   # a retry after a refused place: opening the gripper would drop it from there
                    - IsHolding: {object: "{object}"}
                    # the cubes stand on the table: the grasp's height from the glossary, not the tag's (at level
                    # 2 the camera's mount error put a cube 5 mm low and the pads 2 mm over the table, refused)
                    - SubTree: {ref: PICK, object: "{=}", method: "{pick_method}", on_table: true}
              - MoveTo: {name: carry it high, pose: high}
              # relative_start: first to where the place demonstrations start, relative to where their
              # gripper opens (derived from the model, not copied from the teacher), then the place
              - Fallback:
                  name: place it
                  children:
                    - Skill: {name: place, skill: place, method: "{place_method}", goal: "{spot}", offset: "{offset}", relative_start: true}
                    # the demonstrated way there, 17 cm over the spot with the tool down, is out of the arm's reach
                    # over a far corner of the basket (level 2, seed 4019: 0.62 m out at 0.34 m up; the learned
                    # place from over the spot swung out of reach too): the cube still in hand, straight down
                    - Sequence:
                        name: put it down straight
                        children:
                          - IsHolding: {object: "{object}"}
                          - Log: {message: "the learned place of {object} failed: putting it down with straight moves"}
                          - MoveTo: {name: over the spot, pose: "{spot}", offset: [0.0, 0.0, 0.15]}
                          - MoveTo: {name: down to the spot, pose: "{spot}", offset: "{offset}", speed: 0.1}
                          - GripperOpen
                          - MoveTo: {name: up from the spot, pose: "{spot}", offset: [0.0, 0.0, 0.15]}
              - Inverter: {name: let go, child: {IsHolding: {}}}
              - SubTree: {ref: CHECK_PLACED, _autoremap: true, at: "{spot}"}
