version: 2
name: insert_peg
description: >
  Locates the peg and the block with the hole, picks the peg by its head with the learned pick, INSERTs it
  (the learned insert, re-targeted to the located hole: it turns the peg square to the hole, puts it
  straight down into it, 0.5 mm of clearance on each side, and lets go there) and goes home; judged by `inserted`. Needs the insertion cell: run and eval it with
  `--scene scene_insert` (drivers/sim/assets/scene_insert.xml).
include: [common.yaml]
blackboard:
  pick_method: dmp
  insert_method: dmp
  # the skill that puts the held peg in, how far over the hole's mouth the gripper opens (m; 0.04: the
  # shaft in to the table) and what of the hole's pose it is sent to (top: the mouth, square to the hole;
  # position: the mouth, the tool as it is). `--set insert_skill=place --set insert_depth=0.08 --set
  # insert_to=position` lets the learned place drop it from 1 cm over the mouth instead, as the trees
  # PLACE things on a target (docs/insert.md: it does not go in)
  insert_skill: insert
  insert_depth: 0.04
  insert_to: top
poses:
  # over the peg and the hole block, tool down (the wrist camera 7 cm along +y, 11 cm above the tool)
  look_insert: {position: [0.23, -0.26, 0.30], rpy_deg: [180, 0, 90]}
expect:
  pick:
    - held: {object: peg}
  insert:
    - inserted: {object: peg, into: hole_block}
root:
  Sequence:
    name: insert the peg
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: PICK_PEG, method: "{pick_method}"}
      - SubTree: {ref: INSERT, skill: "{insert_skill}", method: "{insert_method}", depth: "{insert_depth}", to: "{insert_to}"}
      - SubTree: {ref: HOME}

subtrees:
  PICK_PEG:
    description: >
      Looks at the peg and the hole block, locates the peg (the grasp of its head), runs the learned pick
      and checks the gripper holds it; a miss is looked at again and retried, then given up safely.
    ports:
      method: {default: dmp}
    root:
      TryCatch:
        name: pick the peg or give up
        try:
          - Retry:
              attempts: 3
              child:
                Sequence:
                  name: pick the peg
                  children:
                    - GripperOpen
                    - MoveTo: {name: look at the peg and the hole, pose: look_insert}
                    - LocateObject: {object: peg, out: "{peg_at}"}
                    - SubTree: {ref: HOME}
                    - Skill: {skill: pick, method: "{method}", goal: "{peg_at}", object: peg}
                    - IsHolding: {object: peg}
        catch: {SubTree: {ref: GIVE_UP}}

  INSERT:
    description: >
      With the peg held: looks at the hole block again, then down at it from close by, and locates the
      hole's mouth (its height from the glossary, as the block stands on the table; with `to` top, of the
      yaws its square allows the one nearest the held peg's); runs `skill` (the learned insert) from where its
      demonstrations started relative to their end, so that the gripper opens with the TCP `depth` over
      the mouth (the peg down in the hole); checks the gripper let go, comes up and sees the peg in the
      hole.
    ports:
      skill: {default: insert}
      method: {default: dmp}
      depth: {default: 0.04}   # m: the TCP over the mouth when the peg's shaft is in to the table
      to: {default: top, choices: [top, position]}   # LocateObject's grasp of the hole
      in_hole: {default: 0.006}   # m: how far (horizontally) from the hole the peg may be seen once in it
    root:
      Sequence:
        name: insert the peg
        children:
          - MoveTo: {name: look at the hole, pose: look_insert}
          - LocateObject: {object: hole_block, out: "{hole_seen}", on_table: true, grasp: "{to}"}
          # and from 16 cm over it (the camera over the hole, the held peg 7 cm aside), which at level 1
          # located it nearer (docs/insert.md); where the peg hides the tag from there, as first seen
          - Fallback:
              name: the hole from close by
              children:
                - Sequence:
                    children:
                      - MoveTo: {name: look down at the hole, pose: "{hole_seen}", tool_offset: [-0.07, 0.0, -0.16]}
                      - LocateObject: {object: hole_block, out: "{hole_at}", on_table: true, grasp: "{to}", settle: 1.0}
                - SetBlackboard: {key: hole_at, value: "{hole_seen}"}
          - Skill: {skill: "{skill}", method: "{method}", goal: "{hole_at}", offset: [0.0, 0.0, "{depth}"], relative_start: true}
          - Inverter: {child: {IsHolding: {}}}
          - MoveTo: {name: up from the hole, pose: "{hole_at}", offset: [0.0, 0.0, 0.15]}
          # the peg seen standing (within 10 deg) in the hole, the camera over it (from straight above the TCP the open
          # fingers hid its tag): one that jammed at a tilt, fell or was thrown off is seen farther from
          # it (its reference point is 45 mm up: 10 deg of tilt move it 8 mm); seen for 1.5 s, as vision
          # believes an object moved only after a few sightings agree (perception/tracks.py); and at its height: in
          # to the table, the peg's reference point (45 mm up) is 15 mm over the block's 30 mm mouth, while one resting
          # square on the chamfer is seen 26 mm higher, where it is just as near horizontally (level 1, seed 3008)
          - MoveTo: {name: look down at the peg, pose: "{hole_at}", tool_offset: [-0.07, 0.0, -0.16]}
          - ObjectAt: {object: peg, at: "{hole_at}", offset: [0.0, 0.0, 0.015], tolerance: "{in_hole}", height_tolerance: 0.01, upright: 10, settle: 1.5}
