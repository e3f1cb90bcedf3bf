version: 1
name: custom_node
description: Uses the CountDown node type that examples/02_custom_node.py registers.
root:
  Sequence:
    children:
      - CountDown: {ticks: 5, done_at: "{done_at}"}
      - Fallback:  # the second CountDown fails at initialise (12 > limit), the Log runs instead
          children:
            - CountDown: {ticks: 12, done_at: "{too_late}"}
            - Log: {message: "12 ticks refused: over the limit"}
