# expect: 3:11 cannot import plugin 'no_such_module_xyz'
version: 1
plugins: [no_such_module_xyz]
root: Success
