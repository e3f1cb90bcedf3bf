# expect: 3:24 Repeat: 'times' must be at least 1, got 0
version: 1
root: {Repeat: {times: 0, child: Success}}
