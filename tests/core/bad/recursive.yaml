# expect: 9:26 recursive subtree: a -> b -> a
version: 1
root: {SubTree: {ref: a}}
subtrees:
  a:
    root: {SubTree: {ref: b}}
  b:
    root:
      Inverter: {child: {SubTree: {ref: a}}}
