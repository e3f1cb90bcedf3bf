"""The web view of running (or recorded) trees: `ViewServer` and `run_view`."""

from .server import ViewServer, run_view

__all__ = ["ViewServer", "run_view"]
