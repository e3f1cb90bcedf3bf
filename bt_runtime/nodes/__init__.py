"""Node types of the runtime core; importing this package registers them."""

from . import core, hri  # noqa: F401  (register the core and the human-in-the-loop node types)
