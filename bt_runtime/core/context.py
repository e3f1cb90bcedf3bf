"""What running nodes may use besides the blackboard: the clock and the services of a backend."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from .clock import Clock, SteppedClock
from .deadline import Deadlines


class MissingService(LookupError):
    """A node needs a service (a robot, vision, ...) that the backend does not provide."""


@dataclass(frozen=True)
class ServiceDecl:
    """A declared service: what it is and how a backend comes to provide one, and the interface (a class,
    an ABC or a runtime-checkable Protocol) every provided one is an instance of."""

    what: str
    interface: type | None = None


# The services the plugins' nodes use, as they declare them (`declare_service`).
SERVICES: dict[str, ServiceDecl] = {}


def declare_service(name: str, what: str, interface: type | None = None) -> None:
    """Declare the service `name` the declaring plugin's nodes need: `what` says what it is and how a
    backend comes to provide it (shown when one does not); a provided one must be an `interface`."""
    SERVICES[name] = ServiceDecl(what, interface)


def contract_problems(services: dict[str, Any]) -> list[str]:
    """The provided services that are not what their declaration says they are (a bug in a plugin)."""
    return [f"service '{name}' must be a {decl.interface.__name__} ({decl.what}), got {type(value).__name__}"
            for name, value in services.items()
            if (decl := SERVICES.get(name)) is not None and decl.interface is not None
            and not isinstance(value, decl.interface)]


def missing(name: str, services: Iterable[str]) -> str:
    """Why service `name` is not there: what it is, and what the backend provides instead."""
    what = f" ({SERVICES[name].what})" if name in SERVICES else ""
    return f"service '{name}'{what} is not available (the backend provides: {', '.join(sorted(services)) or 'none'})"


@dataclass
class Context:
    """Shared by every node of a tree. `services` holds e.g. "robot", "vision", "hri" by name."""

    clock: Clock = field(default_factory=SteppedClock)
    services: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    deadlines: Deadlines = field(default_factory=Deadlines)  # of the running Timeouts (bt_runtime.core.deadline)
    tick_hooks: list[Callable[[], None]] = field(default_factory=list)   # the backend's (Backend.tick_hooks)

    def service(self, name: str) -> Any:
        try:
            return self.services[name]
        except KeyError:
            raise MissingService(missing(name, self.services)) from None
