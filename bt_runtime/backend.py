"""Backends: the world a tree runs against (MuJoCo, the real arm, a remote driver on the bus).

A backend is registered in the entry-point group ``bt_runtime.backends`` as a factory
``make(options: dict) -> Backend``; options hold what the CLI was given (seed, remote, publish, rate,
headless, tree, and in "args" every parsed option, those plugins add to `run` included: `settings`). The built-in backend ``none`` has a stepped clock and no services.

Parts add services to whatever backend was made through the group ``bt_runtime.services``: each entry
is ``provide(backend, options) -> None`` and may add entries to ``backend.services`` (perception adds
"vision" from the backend's cameras, the HRI channel adds "hri", skills add the model library). They
run in name order after the backend is built.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

from .clock import Clock, SteppedClock
from .errors import UserError
from .registry import did_you_mean


@dataclass
class Backend:
    """A clock and the services nodes use (by name: "robot", "vision", "hri", "glossary", ...)."""

    clock: Clock = field(default_factory=SteppedClock)
    services: dict[str, Any] = field(default_factory=dict)

    def close(self) -> None:
        """Release what the backend holds, the last added first (a service may use those added before
        it), then the clock's steppers; the runner has already halted the tree (and stopped the arm)."""
        for service in reversed(list(self.services.values())):
            close = getattr(service, "close", None)
            if callable(close):
                close()
        self.clock.close()


def settings(options: dict[str, Any]) -> dict[str, Any]:
    """The options with the CLI's parsed arguments (`options["args"]`) beneath them, for providers that
    read command-line settings (bus endpoints, the simulated person) by name."""
    args = options.get("args")
    return {**(vars(args) if args is not None else {}), **options}


def backend_names() -> list[str]:
    return sorted({"none", *(ep.name for ep in entry_points(group="bt_runtime.backends"))})


def make_backend(name: str, options: dict[str, Any]) -> Backend:
    """Build the named backend and let the service providers add to it; an unknown or broken one is a
    UserError naming it. With option `publish` the backend gets a bus session (service "bus") that the
    status publisher and the providers share."""
    backend = _make(name, options)
    if options.get("publish") and "bus" not in backend.services:
        from .bus import Bus, BusConfig  # zenoh only when the run joins the bus

        backend.services["bus"] = Bus(BusConfig.from_options(settings(options)))
    for ep in sorted(entry_points(group="bt_runtime.services"), key=lambda e: e.name):
        try:
            provide = ep.load()
        except ModuleNotFoundError as exc:
            if exc.name == ep.value.split(":")[0]:
                continue  # that part is not installed
            raise UserError(f"service provider '{ep.name}' cannot be loaded: {exc}") from None
        try:
            provide(backend, options)
        except BaseException:
            backend.close()
            raise
    return backend


def _make(name: str, options: dict[str, Any]) -> Backend:
    if name == "none":
        return Backend()
    eps = {ep.name: ep for ep in entry_points(group="bt_runtime.backends")}
    if name not in eps:
        raise UserError(f"unknown robot backend '{name}'{did_you_mean(name, backend_names())}; "
                        f"available: {', '.join(backend_names())}")
    try:
        factory: Callable[[dict[str, Any]], Backend] = eps[name].load()  # the entry point's contract
    except ImportError as exc:
        raise UserError(f"robot backend '{name}' cannot be loaded: {exc}") from None
    return factory(options)
