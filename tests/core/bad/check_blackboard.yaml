# expect: 3:8 CheckBlackboard: give exactly one of 'equals' and 'exists'
version: 1
root: {CheckBlackboard: {key: x}}
