"""`IsNear`: a condition comparing two positions; importing this module registers it."""

import numpy as np
from py_trees.common import Status

from bt_runtime import Leaf, NodeFailure, Param, register_node


@register_node("IsNear", kind="condition", doc="Success when positions `a` and `b` are within `tolerance`.",
               params=[Param("a", "array", required=True, doc="[x, y, z] m"),
                       Param("b", "array", required=True, doc="[x, y, z] m"),
                       Param("tolerance", "number", default=0.01, minimum=0, doc="m")])
class IsNear(Leaf):
    def update(self) -> Status:
        try:
            a, b = (np.asarray(self.p(name), dtype=float).reshape(3) for name in ("a", "b"))
        except ValueError:
            raise NodeFailure(f"a and b must be [x, y, z], got {self.p('a')!r} and {self.p('b')!r}") from None
        distance = float(np.linalg.norm(a - b))
        self.feedback_message = f"{1000 * distance:.1f} mm apart"
        return Status.SUCCESS if distance <= self.p("tolerance") else Status.FAILURE
