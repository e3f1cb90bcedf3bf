"""Closing the simulated backend lets go of it at once: a soak that makes and closes one per episode must
not pile up cells, each with MuJoCo's model and data (28 MB of arena) and the camera's renderer, waiting
for a full garbage collection. The simulated person's stepper reads the clock that steps it (through its
HRI channel): a reference cycle that kept every closed cell alive until the cycle collector ran, and made
the soak's memory grow (bench/soak.py)."""

from __future__ import annotations

import gc
import threading
import weakref

from bt_runtime.core.backend import make_backend
from bt_runtime.core.clock import SteppedClock


def test_closed_sim_backends_are_freed_without_the_cycle_collector():
    # the first renderer imports PyOpenGL, which keeps the exception of a failed optional import and with
    # it the stack it was imported from, this first backend included: once per process
    make_backend("sim", {"seed": 0, "headless": True, "tree": "test"}).close()
    threads = threading.active_count()
    cells, clocks = [], []
    gc.collect()
    gc.disable()
    try:
        for seed in range(3):
            backend = make_backend("sim", {"seed": seed, "headless": True, "tree": "test"})
            assert {"sim", "hri", "vision"} <= set(backend.services)  # the simulated person, the camera
            cells.append(weakref.ref(backend.services["sim"]))
            clocks.append(weakref.ref(backend.clock))
            backend.close()
            del backend
        alive = [ref() for ref in cells + clocks if ref() is not None]
    finally:
        gc.enable()
    assert alive == [], f"still alive after close, held by reference cycles: {alive}"
    assert threading.active_count() == threads


def test_closing_a_stepped_clock_drops_its_steppers():
    clock, steps = SteppedClock(), []
    clock.add_stepper(steps.append)
    clock.close()
    clock.wait(0.1)
    assert steps == [] and clock.now() == 0.1
