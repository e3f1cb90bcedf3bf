# expect: 3:11 included file
version: 1
include: [nowhere.yaml]
root: Success
