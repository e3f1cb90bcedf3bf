# expect: 13:8 expect.pick must be a non-empty list of predicates
# expect: 14:10 expect.pick2 must be a non-empty list of predicates
# expect: 16:7 expect.place[0]: a predicate is a mapping with one key, its name
# expect: 17:16 expect.place[1]: the arguments of 'upright' must be a mapping
# expect: 18:7 expect.place[2]: a predicate's name must be a string, got True (YAML reads on, off, yes, no as booleans
# expect: 19:14 expect.place[3]: unknown key 'item' of each (did you mean 'items'?)
# expect: 19:7 expect.place[3]: each needs items
# expect: 20:42 expect.place[4]: each cannot hold another each
version: 1
blackboard: {recipe: []}
expect:
  # the core checks the section's structure; the evaluator knows the predicates
  pick:
  pick2: []
  place:
    - {held: {object: a}, placed: {object: a, target: tray}}
    - upright: bottle_a
    - on: {object: red_cube, target: tray}
    - each: {item: "{recipe}", as: drink, expect: {held: {object: "{drink}"}}}
    - each: {items: [a], as: x, expect: {each: {items: [b], as: y, expect: held}}}
root: {Wait: {seconds: 1}}
