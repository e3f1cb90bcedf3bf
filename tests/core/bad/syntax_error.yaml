# expect: 4:1 YAML syntax error
version: 1
root: {Wait: {seconds: 1}
