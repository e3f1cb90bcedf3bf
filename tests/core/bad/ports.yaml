# expect: 6:17 SubTree 'pick': missing required port 'object'
# expect: 6:38 unknown port 'objet' of subtree 'pick' (did you mean 'object'?)
version: 1
root:
  Sequence:
    children: [{SubTree: {ref: pick, objet: x}}]
subtrees:
  pick:
    ports: {object: {required: true}}
    root: Success
