version: 1
name: common
description: >
  Subtrees shared by the task trees (include: [common.yaml]): HOME, PICK, PLACE, POUR_DRINK, SHAKE.
  Run on its own it surveys the table and reports the objects it sees.
root:
  Sequence:
    name: survey
    children:
      - SubTree: {ref: HOME}
      - MoveTo: {name: look at the cubes, pose: {position: [0.36, -0.22, 0.40], orientation: [0.7071, -0.7071, 0.0, 0.0]}}
      - DetectObjects: {name: cubes, out: "{cubes}"}
      - MoveTo: {name: look at the table, pose: {position: [0.25, 0.10, 0.42], orientation: [0.683, 0.683, 0.183, 0.183]}}
      - DetectObjects: {name: table, out: "{table}"}
      - Log: {message: "cubes: {cubes}; on the table: {table}"}
      - SubTree: {ref: HOME}

subtrees:
  HOME:
    description: The rest pose, tool down above the middle of the table.
    root:
      MoveTo: {name: home, pose: {position: [0.369, 0.0, 0.197], orientation: [1.0, 0.0, 0.0, 0.0]}}

  LOOK:
    description: Moves the wrist camera to a survey pose (cubes, or table for the tray, basket and glass).
    ports:
      view: {required: true}
    root:
      Fallback:
        children:
          - Sequence:
              children:
                - CheckBlackboard: {key: view, equals: cubes}
                - MoveTo: {name: look at the cubes, pose: {position: [0.36, -0.22, 0.40], orientation: [0.7071, -0.7071, 0.0, 0.0]}}
          - MoveTo: {name: look at the table, pose: {position: [0.25, 0.10, 0.42], orientation: [0.683, 0.683, 0.183, 0.183]}}

  PICK:
    description: >
      Looks, locates the object, runs the learned pick (the gripper closes at the located grasp pose)
      and checks the gripper holds it; a miss is re-detected and retried, then given up safely (gripper
      open, arm home, failure).
    ports:
      object: {required: true}
      method: {default: dmp}
      view: {default: cubes}
    root:
      Fallback:
        name: pick or give up
        children:
          - Retry:
              attempts: 3
              child:
                Sequence:
                  name: pick
                  children:
                    - GripperOpen
                    - SubTree: {ref: LOOK, view: "{view}"}
                    - LocateObject: {object: "{object}", out: "{grasp}", grasp: top}
                    - Skill: {skill: pick, method: "{method}", goal: "{grasp}", object: "{object}"}
                    - IsHolding: {object: "{object}"}
          - Sequence:
              name: give up the pick
              children:
                - GripperOpen
                - SubTree: {ref: HOME}
                - Failure

  LOCATE_TARGET:
    description: >
      Locates a place target (tray, basket) from the table view and writes its position to `out`; done
      before picking, because a held object hides part of the wrist camera's view.
    ports:
      target: {required: true}
      out: {required: true}
    root:
      Sequence:
        name: locate the target
        children:
          - SubTree: {ref: LOOK, view: table}
          - LocateObject: {object: "{target}", out: "{out}", grasp: position}

  PLACE:
    description: >
      Runs the learned place so that the gripper opens `height` above `spot` (a target's position from
      LOCATE_TARGET) and checks that the gripper let go.
    ports:
      spot: {required: true}
      height: {default: 0.03}
      method: {default: dmp}
    root:
      Sequence:
        name: place
        children:
          - SetBlackboard: {key: lift, value: [0.0, 0.0, "{height}"]}
          - Skill: {skill: place, method: "{method}", goal: "{spot}", offset: "{lift}"}
          - Inverter: {child: {IsHolding: {}}}
