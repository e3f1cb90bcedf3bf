# expect: 7:9 a node is a mapping with exactly one key, the node type (found: Wait, Log)
# expect: 8:9 expected a node: a node type, or a mapping {NodeType: {parameters}}
version: 1
root:
  Sequence:
    children:
      - {Wait: {seconds: 1}, Log: {message: x}}
      - 42
