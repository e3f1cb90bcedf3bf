"""The runner's GIL switch interval: short while a tree ticks in real time, Python's own otherwise."""

from __future__ import annotations

import sys

import pytest
from helpers import build

from bt_runtime import Runner
from bt_runtime.core.clock import SteppedClock, WallClock
from bt_runtime.run import runner


class Intervals:
    """An observer noting the switch interval at every tick."""

    def __init__(self):
        self.seen: set[float] = set()

    def start(self, tree, context) -> None:
        pass

    def tick(self, tree, tick_count, now) -> None:
        self.seen.add(sys.getswitchinterval())

    def stop(self, tree, status) -> None:
        pass


@pytest.mark.parametrize("clock, during", [(WallClock, runner.REALTIME_SWITCH_S), (SteppedClock, None)])
def test_a_run_in_real_time_ticks_with_the_short_switch_interval_and_restores_it(tmp_path, clock, during):
    before = sys.getswitchinterval()
    assert before != runner.REALTIME_SWITCH_S   # Python's default, 5 ms
    intervals = Intervals()
    Runner(build(tmp_path, "root: {Wait: {seconds: 0.1}}\n"), clock=clock(), rate=50, time_limit=5,
           observers=[intervals]).run()
    assert intervals.seen == {before if during is None else during}
    assert sys.getswitchinterval() == before
