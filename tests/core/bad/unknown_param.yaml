# expect: 4:15 unknown parameter 'secnds' for Wait (did you mean 'seconds'?)
# expect: 4:8 Wait: missing required parameter 'seconds'
version: 1
root: {Wait: {secnds: 1}}
