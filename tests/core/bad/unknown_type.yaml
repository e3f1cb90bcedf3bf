# expect: 5:17 unknown node type 'Sequense' (did you mean 'Sequence'?)
version: 1
root:
  Fallback:
    children: [{Sequense: {children: [Success]}}, Success]
