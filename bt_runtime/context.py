"""What running nodes may use besides the blackboard: the clock and the services of a backend."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .clock import Clock, SteppedClock
from .deadline import Deadlines


class MissingService(LookupError):
    """A node needs a service (a robot, vision, ...) that the backend does not provide."""


@dataclass
class Context:
    """Shared by every node of a tree. `services` holds e.g. "robot", "vision", "hri" by name."""

    clock: Clock = field(default_factory=SteppedClock)
    services: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    deadlines: Deadlines = field(default_factory=Deadlines)  # of the running Timeouts (bt_runtime.deadline)

    def service(self, name: str) -> Any:
        try:
            return self.services[name]
        except KeyError:
            raise MissingService(
                f"service '{name}' is not available (backend provides: {', '.join(sorted(self.services)) or 'none'})"
            ) from None
