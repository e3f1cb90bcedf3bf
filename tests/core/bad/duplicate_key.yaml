# expect: 6:5 duplicate key 'seconds' (first at line 5)
version: 1
root:
  Wait:
    seconds: 1
    seconds: 2
