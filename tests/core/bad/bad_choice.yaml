# expect: 3:28 Parallel: 'success' must be one of 'all', 'one', got 'al' (did you mean 'all'?)
version: 1
root: {Parallel: {success: al, children: [Success]}}
