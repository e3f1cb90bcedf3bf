# expect: 5:15 'children' is empty: a composite needs at least one child
version: 1
root:
  Sequence:
    children: []
