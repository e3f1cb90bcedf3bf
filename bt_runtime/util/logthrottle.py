"""Warnings that repeat (a broken publisher at 100 Hz, a camera without a pose) logged at most every few
seconds per key, counting the ones held back in between."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable


class ThrottledWarning:
    """`warn(key, text)` logs `text` on `logger` unless a warning for `key` was logged less than `interval`
    seconds ago; the next one logged says how many were held back."""

    def __init__(self, logger: logging.Logger, interval: float = 5.0, clock: Callable[[], float] = time.monotonic):
        self.logger, self.interval, self.clock = logger, interval, clock
        self._last: dict[str, tuple[float, int]] = {}

    def __call__(self, key: str, text: str) -> None:
        now = self.clock()
        last, dropped = self._last.get(key, (-math.inf, 0))
        if now - last < self.interval:
            self._last[key] = (last, dropped + 1)
            return
        more = f" ({dropped} more dropped since the last warning)" if dropped else ""
        self.logger.warning("%s%s", text, more)
        self._last[key] = (now, 0)

    def reset(self, key: str) -> None:
        """The problem behind `key` is over: its next warning is logged at once."""
        self._last.pop(key, None)
