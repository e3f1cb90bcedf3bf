"""Clocks: stepped time advances the simulators; paced time also holds the period in wall time."""

import time

from bt_runtime.core.clock import PacedClock, SteppedClock, WallClock


def test_stepped_clock_steps_simulators_by_the_period():
    clock, steps = SteppedClock(), []
    clock.add_stepper(steps.append)
    for _ in range(3):
        clock.wait(0.02)
    assert steps == [0.02] * 3 and abs(clock.now() - 0.06) < 1e-12


def test_paced_clock_holds_wall_time_and_steps_the_simulation():
    stepped, steps = SteppedClock(), []
    stepped.add_stepper(steps.append)
    clock = PacedClock(stepped)
    t0 = time.monotonic()
    for _ in range(10):
        clock.wait(0.02)
    assert time.monotonic() - t0 >= 0.18  # ten periods of 20 ms, the first one starting the schedule
    assert len(steps) == 10 and abs(clock.now() - 0.2) < 1e-12


def test_wall_clock_counts_overruns():
    clock = WallClock()
    clock.wait(0.01)
    time.sleep(0.03)
    clock.wait(0.01)
    assert clock.overruns == 1
