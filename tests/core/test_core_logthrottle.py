"""ThrottledWarning: one warning per key and interval, the held-back count, reset."""

import logging

from bt_runtime.util.logthrottle import ThrottledWarning


def test_warnings_are_held_back_per_key_counted_and_reset(caplog):
    now = [0.0]
    warn = ThrottledWarning(logging.getLogger("test.throttle"), interval=5.0, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="test.throttle"):
        warn("a", "first")
        warn("a", "held back")
        warn("b", "other key")
        now[0] = 5.0
        warn("a", "again")
        warn("a", "held back")
        warn.reset("a")
        warn("a", "after reset")
    assert [r.getMessage() for r in caplog.records] == [
        "first", "other key", "again (1 more dropped since the last warning)", "after reset"]
