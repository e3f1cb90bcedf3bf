version: 1
name: core_demo
description: A robot-free tree exercising the core nodes (runs with --robot none).
blackboard:
  orders: [red_cube, green_cube, blue_cube]
root:
  Sequence:
    name: serve orders
    children:
      - Log: {message: "starting"}
      - ForEach:
          items: "{orders}"
          as: order
          child:
            SubTree: {ref: handle, item: "{order}"}
      - CheckBlackboard: {key: last_done, exists: true}
      - Log: {message: "last done: {last_done}"}
subtrees:
  handle:
    ports:
      item: {required: true}
      seconds: {default: 0.2}
    root:
      TryCatch:
        try:
          - Timeout:
              seconds: 2.0
              child:
                Sequence:
                  children:
                    - Switch:
                        variable: "{item}"
                        cases:
                          red_cube: {Log: {message: "{item}: the first of the usual orders"}}
                          blue_cube: {Log: {message: "{item}: the last of the usual orders"}}
                        default: {Log: {message: "{item}"}}
                    - Wait: {seconds: "{seconds}"}
                    - SetBlackboard: {key: /last_done, value: "{item}"}
        catch: {Log: {message: "gave up on {item}", level: warning}}
