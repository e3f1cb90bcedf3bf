"""Backends: the world a tree runs against (MuJoCo, the real arm, a remote driver on the bus).

A backend is registered in the entry-point group ``bt_runtime.backends`` as a factory
``make(options: dict) -> Backend``; options hold what the CLI was given (seed, remote, publish, rate,
headless, tree, and in "args" every parsed option, those plugins add to `run` included: `settings`). The built-in backend ``none`` has a stepped clock and no services.

Parts add services to whatever backend was made through the group ``bt_runtime.services``: each entry
is ``provide(backend, options) -> None`` and may add entries to ``backend.services`` (perception adds
"vision" from the backend's cameras, the HRI channel adds "hri", skills add the model library). They
run after the backend is built, each after the providers of what it reads (`service_provider`: what a
provider `provides` and `requires`), in name order otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from graphlib import CycleError, TopologicalSorter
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
    # called by the runner after every tick, in the thread that ticks (a remote arm's lease heartbeat)
    tick_hooks: list[Callable[[], None]] = field(default_factory=list)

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
    providers = {}
    for ep in entry_points(group="bt_runtime.services"):
        try:
            providers[ep.name] = ep.load()
        except ModuleNotFoundError as exc:
            if exc.name == ep.value.split(":")[0]:
                continue  # that part is not installed
            raise UserError(f"service provider '{ep.name}' cannot be loaded: {exc}") from None
    for name in provider_order(providers):
        try:
            providers[name](backend, options)
        except BaseException:
            backend.close()
            raise
    return backend


def service_provider(provides: tuple[str, ...] = (), requires: tuple[str, ...] = ()):
    """Decorator of a service provider (entry point group `bt_runtime.services`): the services it adds and
    those it reads when present, whose providers then run before it."""
    def declare(provide: Callable[[Backend, dict[str, Any]], None]):
        provide.provides, provide.requires = tuple(provides), tuple(requires)  # type: ignore[attr-defined]
        return provide
    return declare


def provider_order(providers: dict[str, Callable]) -> list[str]:
    """The providers' names, each after those that provide what it requires (ties in name order); a
    UserError naming them when they require each other."""
    graph = TopologicalSorter({
        name: {other for other, q in providers.items()
               if other != name and set(getattr(q, "provides", ())) & set(getattr(p, "requires", ()))}
        for name, p in providers.items()})
    try:
        graph.prepare()
    except CycleError as exc:
        raise UserError(f"service providers require each other's services: {' -> '.join(exc.args[1])}") from None
    order = []
    while graph.is_active():
        ready = sorted(graph.get_ready())
        order += ready
        graph.done(*ready)
    return order


def _make(name: str, options: dict[str, Any]) -> Backend:
    if name == "none":
        return Backend()
    eps = {ep.name: ep for ep in entry_points(group="bt_runtime.backends")}
    if name not in eps:
        raise UserError(f"unknown robot backend '{name}'{did_you_mean(name, backend_names())}; "
                        f"available: {', '.join(backend_names())}")
    try:
        factory = eps[name].load()
    except ImportError as exc:
        raise UserError(f"robot backend '{name}' cannot be loaded: {exc}") from None
    return factory(options)
