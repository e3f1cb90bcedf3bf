"""A real simulated cell for the predicate tests, reset to the same layout before each test."""

import pytest

from drivers.sim import SimCell


@pytest.fixture(scope="module")
def sim():
    return SimCell(seed=3)


@pytest.fixture
def cell(sim):
    sim.reset(3)
    return sim
