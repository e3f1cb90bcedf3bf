version: 1
name: handover
description: >
  Subtrees of the handovers with a person (the thesis' section 4.7.4), for trees that include this file:
  BRING_TO_HUMAN (the arm holds an object out to the person, who works on it), GIVE_TO_HUMAN (the person
  takes it), POUR_WITH_HELP (take a closed bottle, have it opened, pour, give it back to be closed and put
  away) and SHAKE_AND_SERVE (shake the lidded glass and give it to the person). The handover pose is the
  cell's `human` site: (0.40, -0.38, 0.30), a side grasp (tool x up: a held bottle stays upright)
  approaching along yaw -90 deg (towards the person). Run on its own it hands the glass to the person.
include: [common.yaml]
root:
  Sequence:
    name: hand the glass over
    children:
      - SubTree: {ref: HOME}
      - SubTree: {ref: PICK_STRAIGHT, object: glass, view: glass, above: 0.08, back: -0.06, lift: 0.12, out: "{stood_at}"}
      - SubTree: {ref: GIVE_TO_HUMAN, object: glass, action: take, prompt: "Please take the glass"}
      - SubTree: {ref: HOME}

subtrees:
  TO_HUMAN:
    description: >
      Moves the held object to the handover pose `at` by way of `via` (the tool turned to approach along
      +x): turned straight from a grasp approaching along +y, the arm would stretch out past the elbow
      singularity.
    ports:
      at: {required: true}
      via: {required: true}
    root:
      Sequence:
        name: to the person
        children:
          - MoveTo: {name: turn towards the person, pose: "{via}"}
          - MoveTo: {name: to the person, pose: "{at}"}

  BRING_TO_HUMAN:
    description: >
      Holds `object` out at the handover pose `at` and asks the person to do `action` to it while the arm
      holds it (`uncap`: they open it). Waits up to `timeout` s; a refusal or no answer is
      asked again once; then the arm goes home holding the object and the subtree fails.
    ports:
      object: {required: true}
      action: {required: true}   # a VERB the person does to `object`
      prompt: {required: true}
      timeout: {default: 60}
      at: {default: {position: [0.40, -0.38, 0.30], orientation: [0.5, -0.5, 0.5, 0.5]}}
      via: {default: {position: [0.40, -0.15, 0.30], orientation: [0.7071, 0.0, 0.7071, 0.0]}}
    root:
      Fallback:
        name: hold it out or stop safely
        memory: true   # once given up, stay on the safe branch
        children:
          - Sequence:
              name: hold it out
              children:
                - IsHolding: {object: "{object}"}
                - SubTree: {ref: TO_HUMAN, at: "{at}", via: "{via}"}
                - Retry:
                    attempts: 2
                    child:
                      AskHuman: {prompt: "{prompt}", action: "{action}", object: "{object}", timeout: "{timeout}"}
          - Sequence:
              name: no help came
              children:
                - Log: {message: "no help with {object}: {prompt}"}
                - SubTree: {ref: HOME}
                - Failure

  GIVE_TO_HUMAN:
    description: >
      Holds `object` out at the handover pose `at`, asks the person to take it (`action`: `take`
      keeps it, `put_away` closes it and stands it in their corner), lets go once they
      confirm, backs away, checks the gripper is empty and goes home by way of `back`
      (the tool approaching along yaw 60 deg: straight home the wrist ends a turn wound up, and a look
      at the table from there fails at the joint limits). A refusal or no answer within `timeout` s is
      asked again once; then the arm goes home still holding the object and the subtree fails.
    ports:
      object: {required: true}
      action: {required: true}   # a VERB the person does to `object`
      prompt: {required: true}
      timeout: {default: 60}
      at: {default: {position: [0.40, -0.38, 0.30], orientation: [0.5, -0.5, 0.5, 0.5]}}
      via: {default: {position: [0.40, -0.15, 0.30], orientation: [0.7071, 0.0, 0.7071, 0.0]}}
      back: {default: {position: [0.35, -0.10, 0.30], orientation: [0.6124, 0.3536, 0.6124, -0.3536]}}
    root:
      Fallback:
        name: hand it over or stop safely
        memory: true   # once given up, stay on the safe branch
        children:
          - Sequence:
              name: hand it over
              children:
                - IsHolding: {object: "{object}"}
                - SubTree: {ref: TO_HUMAN, at: "{at}", via: "{via}"}
                - Retry:
                    attempts: 2
                    child:
                      AskHuman: {prompt: "{prompt}", action: "{action}", object: "{object}", timeout: "{timeout}"}
                - GripperOpen
                - MoveTo: {name: back away, pose: "{at}", tool_offset: [0.0, 0.0, -0.1]}
                - Inverter: {child: {IsHolding: {}}}
                - MoveTo: {name: turn back, pose: "{back}"}
                - SubTree: {ref: HOME}
          - Sequence:
              name: not taken
              children:
                - Log: {message: "{object} not taken: {prompt}"}
                - SubTree: {ref: HOME}
                - Failure

  BACK_FROM_HUMAN:
    description: From the handover pose back to `to` plus `offset` (base frame), by way of `back`.
    ports:
      to: {required: true}
      offset: {default: [0.0, 0.0, 0.0]}
      back: {default: {position: [0.35, -0.10, 0.30], orientation: [0.6124, 0.3536, 0.6124, -0.3536]}}

    root:
      Sequence:
        name: back from the person
        children:
          - MoveTo: {name: turn back, pose: "{back}"}
          - MoveTo: {name: back over the table, pose: "{to}", offset: "{offset}"}

  POUR_WITH_HELP:
    description: >
      Takes the closed `bottle`, has the person uncork it at the handover pose, pours `tilt` degrees'
      worth over the glass (located beforehand: `glass_at`) and gives the bottle back to the person, who
      corks it and puts it away.
    ports:
      bottle: {required: true}
      glass_at: {required: true}
      tilt: {default: 60}
      pour_method: {default: dmp}
      timeout: {default: 60}
    root:
      Sequence:
        name: pour with help
        children:
          - SubTree: {ref: PICK_STRAIGHT, object: "{bottle}", view: drinks, above: 0.2, lift: 0.13, out: "{stood_at}"}
          - SubTree: {ref: BRING_TO_HUMAN, object: "{bottle}", action: uncap, prompt: "Please uncork the bottle", timeout: "{timeout}"}
          - SubTree: {ref: BACK_FROM_HUMAN, to: "{stood_at}", offset: [0.0, 0.0, 0.13]}
          - SubTree: {ref: POUR, glass_at: "{glass_at}", tilt: "{tilt}", method: "{pour_method}"}
          - SubTree: {ref: GIVE_TO_HUMAN, object: "{bottle}", action: put_away, prompt: "Please cork the bottle and put it away", timeout: "{timeout}"}

  SHAKE_AND_SERVE:
    description: >
      Takes the (lidded) glass, runs the learned shake where it was lifted and gives the glass to the
      person.
    ports:
      duration_scale: {default: 1.0}
      method: {default: dmp}
      timeout: {default: 60}
    root:
      Sequence:
        name: shake and serve
        children:
          - SubTree: {ref: PICK_STRAIGHT, object: glass, view: glass, above: 0.08, back: -0.06, lift: 0.12, out: "{stood_at}"}
          - Skill: {name: shake, skill: shake, method: "{method}", duration_scale: "{duration_scale}"}
          - SubTree: {ref: GIVE_TO_HUMAN, object: glass, action: take, prompt: "Please take the glass", timeout: "{timeout}"}
