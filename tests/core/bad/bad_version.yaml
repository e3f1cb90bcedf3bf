# expect: 2:10 unsupported version 3 (this runtime reads version 1 or 2)
version: 3
root: Success
