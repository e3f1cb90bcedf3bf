"""What running nodes may use besides the blackboard: the clock and the services of a backend."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .clock import Clock, SteppedClock
from .deadline import Deadlines


class MissingService(LookupError):
    """A node needs a service (a robot, vision, ...) that the backend does not provide."""


# What each service is and how a user gets one, as the plugins that use it declare (`declare_service`).
SERVICES: dict[str, str] = {}


def declare_service(name: str, what: str) -> None:
    """Declare the service `name` the declaring plugin's nodes need: `what` says what it is and how a
    backend comes to provide it (shown when one does not)."""
    SERVICES[name] = what


def missing(name: str, services) -> str:
    """Why service `name` is not there: what it is, and what the backend provides instead."""
    what = f" ({SERVICES[name]})" if name in SERVICES else ""
    return f"service '{name}'{what} is not available (the backend provides: {', '.join(sorted(services)) or 'none'})"


@dataclass
class Context:
    """Shared by every node of a tree. `services` holds e.g. "robot", "vision", "hri" by name."""

    clock: Clock = field(default_factory=SteppedClock)
    services: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    deadlines: Deadlines = field(default_factory=Deadlines)  # of the running Timeouts (bt_runtime.deadline)
    tick_hooks: list[Callable[[], None]] = field(default_factory=list)   # the backend's (Backend.tick_hooks)

    def service(self, name: str) -> Any:
        try:
            return self.services[name]
        except KeyError:
            raise MissingService(missing(name, self.services)) from None
