# expect: 3:23 unknown subtree 'pik' (did you mean 'pick'?)
version: 1
root: {SubTree: {ref: pik}}
subtrees:
  pick:
    root: Success
