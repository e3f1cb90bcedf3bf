"""Node types of the runtime core; importing this package registers them."""

from . import core  # noqa: F401  (registers the core node types)
