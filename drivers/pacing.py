"""Wall-clock pacing of a periodic loop: the servo stream, the emulator's reports."""

from __future__ import annotations

import time


def pace(deadline: float, period: float) -> float:
    """Sleep until `deadline + period` and return it; when that is already past, return now instead: a late
    loop restarts its schedule rather than bursting to catch up."""
    deadline += period
    delay = deadline - time.monotonic()
    if delay > 0:
        time.sleep(delay)
        return deadline
    return time.monotonic()
