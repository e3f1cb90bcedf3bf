# expect: 2:1 missing 'version' (this runtime reads version 1 or 2)
root: Success
