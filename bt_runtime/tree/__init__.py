"""Tree files: YAML and BehaviorTree.CPP XML read into a checked document, its JSON Schema, and the py_trees tree built from it."""
