"""The simulated cell's caps and lid as a tree's `setup:` assumes them at its start, and the cell's capping
station (the service "capping_station" that `CapContainer` uses). The cell starts with every container
closed (drivers/sim/assets/scene.xml); a task without a helper assumes some open, as the person would have
left them. The real cell has neither: there the run prints the assumed state for the person to check, and
a tree that caps a container mid-task asks the person (prepare_mixture_hrc)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .names import CAPS


class CellCaps:
    """Opens and closes the cell's containers by teleporting their cap or lid (`SimCell.remove_cap`,
    `put_cap`): the one thing in the simulated cell that no simulated arm or person does."""

    def __init__(self, cell) -> None:
        self._cell = cell

    def arrange(self, setup: Mapping[str, Sequence[str]]) -> None:
        """Put each container of `setup` (state -> names; states open and closed) in that state;
        ValueError naming one that has no cap or lid."""
        for state, names in setup.items():
            for name in names:
                self._check(name, f"setup.{state}")
                if state == "open" and self._cell.is_capped(name):
                    self._cell.remove_cap(name)
                elif state == "closed" and not self._cell.is_capped(name):
                    self._cell.put_cap(name)

    def cap(self, container: str) -> None:
        """The capping station puts `container`'s cap or lid on, wherever it stands."""
        self._check(container, "container")
        if not self._cell.is_capped(container):
            self._cell.put_cap(container)

    def is_capped(self, container: str) -> bool:
        self._check(container, "container")
        return self._cell.is_capped(container)

    @staticmethod
    def _check(name: str, where: str) -> None:
        if name not in CAPS:
            raise ValueError(f"{where}: '{name}' has no cap or lid (containers: {', '.join(CAPS)})")
