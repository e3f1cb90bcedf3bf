"""Backends: the world a tree runs against (MuJoCo, the real arm, a remote driver on the bus).

A backend is registered in the entry-point group ``bt_runtime.backends`` as a factory
``make(options: dict) -> Backend``; options hold what the CLI was given (seed, remote, publish, rate,
headless, tree, and in "args" every parsed option, those plugins add to `run` included: `settings`). The built-in backend ``none`` has a stepped clock and no services.

Parts add services to whatever backend was made through the group ``bt_runtime.services``: each entry
is ``provide(backend, options) -> None`` and may add entries to ``backend.services`` (perception adds
"vision" from the backend's cameras, the HRI channel adds "hri", skills add the model library). They
run after the backend is built, each after the providers of what it reads (`service_provider`: what a
provider `provides` and `requires`), in name order otherwise. A provider may also `prepare` before the
backend is built: work that would stall a connected driver (making a GL context holds the interpreter
past the xArm driver's link watchdog) is done before the arm connects.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from graphlib import CycleError, TopologicalSorter
from importlib.metadata import entry_points
from typing import Any, Protocol, TypeVar

from ..util.errors import UserError
from .clock import Clock, SteppedClock
from .context import contract_problems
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
        _close(reversed(list(self.services.values())))
        self.clock.close()


class CellSetup(Protocol):
    """The service "setup": puts the cell in the state a tree's `setup:` assumes (the simulated cell);
    ValueError naming what it cannot put so."""

    def arrange(self, setup: Mapping[str, Sequence[str]]) -> None: ...


def arrange_cell(backend: Backend, setup: Mapping[str, Sequence[str]], where: str) -> str | None:
    """Put the cell in the state the tree (file `where`) assumes at its start, through the backend's
    service "setup"; without one (nothing arranges a real cell), the notice for the person to check it
    by. A state the service refuses is a UserError naming the file."""
    if not setup:
        return None
    service: CellSetup | None = backend.services.get("setup")
    if service is None:
        wanted = "; ".join(f"{', '.join(names)} {state}" for state, names in setup.items())
        return f"{where} assumes at its start: {wanted}; this backend does not arrange it: check the cell"
    try:
        service.arrange(setup)
    except ValueError as exc:
        raise UserError(f"{where}: cannot arrange the cell: {exc}") from None
    return None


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
    factory = _factory(name)
    providers: dict[str, Callable[[Backend, dict[str, Any]], None]] = {}
    for ep in entry_points(group="bt_runtime.services"):
        try:
            providers[ep.name] = ep.load()
        except ModuleNotFoundError as exc:
            if exc.name == ep.value.split(":")[0]:
                continue  # that part is not installed
            raise UserError(f"service provider '{ep.name}' cannot be loaded: {exc}") from None
    prepared = _prepare(name, providers, options)
    backend: Backend | None = None
    try:
        backend = factory(options)
        if options.get("publish") and "bus" not in backend.services:
            from ..bus.session import Bus, BusConfig  # zenoh only when the run joins the bus

            backend.services["bus"] = Bus(BusConfig.from_options(settings(options)))
        for provider in provider_order(providers):
            given = {**options, "prepared": prepared.pop(provider)} if provider in prepared else options
            providers[provider](backend, given)
    except BaseException:
        if backend is not None:
            backend.close()
        _close(prepared.values())   # those no provider was handed yet
        raise
    problems = contract_problems(backend.services)
    if problems:   # a plugin's bug: said before any node meets it
        backend.close()
        raise UserError(f"robot backend '{name}': " + "; ".join(problems))
    return backend


_Provider = TypeVar("_Provider", bound=Callable[[Backend, dict[str, Any]], None])


def service_provider(provides: tuple[str, ...] = (), requires: tuple[str, ...] = (),
                     prepare: Callable[[str, dict[str, Any]], Any] | None = None) -> Callable[[_Provider], _Provider]:
    """Decorator of a service provider (entry point group `bt_runtime.services`): the services it adds and
    those it reads when present, whose providers then run before it. `prepare(backend_name, options)`, when
    given, runs before the backend is built; what it returns (None: nothing) is handed to the provider as
    `options["prepared"]`, which owns it from then on (closed with the backend once it is a service), and
    closed unused if the backend or an earlier provider fails."""
    def declare(provide: _Provider) -> _Provider:
        provide.provides, provide.requires = tuple(provides), tuple(requires)  # type: ignore[attr-defined]
        provide.prepare = prepare  # type: ignore[attr-defined]
        return provide
    return declare


def _prepare(name: str, providers: dict[str, Callable[..., Any]], options: dict[str, Any]) -> dict[str, Any]:
    """The providers' `prepare` results for backend `name`, made before it is built (those made closed if
    one fails)."""
    prepared: dict[str, Any] = {}
    for provider in sorted(providers):
        prepare = getattr(providers[provider], "prepare", None)
        if prepare is None:
            continue
        try:
            made = prepare(name, options)
        except BaseException:
            _close(prepared.values())
            raise
        if made is not None:
            prepared[provider] = made
    return prepared


def _close(things: Iterable[Any]) -> None:
    for thing in things:
        close = getattr(thing, "close", None)
        if callable(close):
            close()


def provider_order(providers: dict[str, Callable[..., Any]]) -> list[str]:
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
    order: list[str] = []
    while graph.is_active():
        ready = sorted(graph.get_ready())
        order += ready
        graph.done(*ready)
    return order


def _factory(name: str) -> Callable[[dict[str, Any]], Backend]:
    if name == "none":
        return lambda _options: Backend()
    eps = {ep.name: ep for ep in entry_points(group="bt_runtime.backends")}
    if name not in eps:
        raise UserError(f"unknown robot backend '{name}'{did_you_mean(name, backend_names())}; "
                        f"available: {', '.join(backend_names())}")
    try:
        factory: Callable[[dict[str, Any]], Backend] = eps[name].load()  # the entry point's contract
    except ImportError as exc:
        raise UserError(f"robot backend '{name}' cannot be loaded: {exc}") from None
    return factory
