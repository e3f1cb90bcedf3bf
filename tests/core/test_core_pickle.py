"""A checked tree pickles (eval sends it to worker processes) with its node specs intact."""

import pickle
from pathlib import Path

from bt_runtime import read_tree

TREES = Path(__file__).resolve().parents[2] / "trees"


def test_a_pickled_tree_keeps_which_params_have_no_default():
    doc = read_tree(TREES / "pick_and_place.yaml")
    copy = pickle.loads(pickle.dumps(doc))

    def params(node):
        yield from ((node.type, p.name, p.has_default, p.default) for p in node.spec.params.values())
        for child in node.children:
            yield from params(child)

    before, after = list(params(doc.root)), list(params(copy.root))
    assert before == after
    assert any(not has for _, _, has, _ in after)   # some of them have none
