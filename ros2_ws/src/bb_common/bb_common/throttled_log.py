"""Throttled log calls that cost nothing while they are throttled.

rclpy's logger works out its caller (``inspect.getframeinfo`` and ``os.path.realpath`` of each
frame's file) before it looks at ``throttle_duration_sec``: about 250 us per call on this
machine, also for a message it then drops. A node that warns on every sample while a fault
lasts (a saturated IMU after an impact, a flood of bad commands) would fall behind exactly
then. :class:`ThrottledLogger` decides first, per call site (its code and line, as rclpy
throttles), on the wall clock, and calls the logger only for a message that goes out.
"""

from __future__ import annotations

import math
import sys
import time


class ThrottledLogger:
    """``warning``/``error``/``info(text, period)``: ``text`` at most once per ``period``
    seconds (wall clock) from each call site, through ``logger`` (an rclpy logger)."""

    def __init__(self, logger, clock=time.monotonic):
        self.logger = logger
        self._clock = clock
        self._next: dict = {}        # call site -> clock time from which it may log again
        self.suppressed = 0          # calls not passed on (for tests and curiosity)

    def _due(self, period: float) -> bool:
        caller = sys._getframe(2)
        site = (caller.f_code, caller.f_lineno)
        now = self._clock()
        if now < self._next.get(site, -math.inf):
            self.suppressed += 1
            return False
        self._next[site] = now + period
        return True

    def warning(self, text: str, period: float) -> None:
        if self._due(period):
            self.logger.warning(text)

    def error(self, text: str, period: float) -> None:
        if self._due(period):
            self.logger.error(text)

    def info(self, text: str, period: float) -> None:
        if self._due(period):
            self.logger.info(text)
