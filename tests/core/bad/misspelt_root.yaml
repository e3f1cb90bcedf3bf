# expect: 4:1 unknown top-level key 'roots' (did you mean 'root'?)
# expect: 3:1 missing 'root' (the tree's root node)
version: 1
roots: Success
