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
      - Log: {message: "{last_done}"}
subtrees:
  handle:
    ports:
      item: {required: true}
      seconds: {default: 0.2}
    root:
      Timeout:
        seconds: 2.0
        child:
          Sequence:
            children:
              - Log: {message: "{item}"}
              - Wait: {seconds: "{seconds}"}
              - SetBlackboard: {key: /last_done, value: "{item}"}
