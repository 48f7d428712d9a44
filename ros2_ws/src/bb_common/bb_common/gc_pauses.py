"""Python's cyclic garbage collector in a real-time node: frozen start-up, timed collections.

A node process holds some 80 000 objects once rclpy, numpy and its own modules are imported;
a full (generation 2) collection walks all of them, 17-20 ms on this project's 2-core machine
idle, several times that when the process waits for a core meanwhile. In a 200 Hz loop whose
controller cuts the motors when the estimate is 50 ms old, that is a stall the robot feels.

- :func:`freeze` (called by ``bb_common.node_runtime`` once a node is built): one collection,
  then ``gc.freeze()``: everything alive after start-up (modules, the node, its cores) moves to
  the permanent generation and is never walked again; later collections walk only what the
  node allocated since. Reference counting frees as before; only cycles made after the freeze
  wait for a collection, as they always did.
- :class:`PauseMonitor`: times every collection (``gc.callbacks``) and keeps counts by
  generation, the longest, and how many took longer than ``slow`` seconds, so a node can say so
  (``summary()``) and warn (``on_slow``).

Measured (2026-12-15, the launcher's real-time default, four 60 s runs with ``ros2`` commands,
with and without the freeze): no collection in any node took longer than ``SLOW``; full
collections are rare (Python 3.11 defers them until the long-lived objects grew by a quarter),
so the freeze is a bound on a rare stall, not a cure for the stale-estimate cuts of those runs.

Pure Python, no rclpy; the clock is injectable for tests.
"""

from __future__ import annotations

import gc
import time
from typing import Callable

SLOW = 0.01   # s: a collection this long is a tenth of a 200 Hz loop's deadline (5 ms x 2)


def freeze() -> int:
    """Collect once, then move every object alive now to the permanent generation.

    Returns the number of objects frozen (``gc.get_freeze_count()``).
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


class PauseMonitor:
    """Times the garbage collector's collections of this process.

    Parameters
    ----------
    slow : float
        Seconds; a collection longer than this is counted in ``slow_count`` and passed to
        ``on_slow(generation, seconds)`` (e.g. a node's throttled warning).
    clock : callable
        Monotonic seconds (``time.perf_counter`` by default).
    """

    def __init__(self, slow: float = SLOW, clock: Callable[[], float] = time.perf_counter,
                 on_slow: Callable[[int, float], None] | None = None):
        if not (isinstance(slow, (int, float)) and slow > 0):
            raise ValueError(f'slow must be a number > 0 s, got {slow!r}')
        self.slow = float(slow)
        self._clock = clock
        self._on_slow = on_slow
        self._started: float | None = None
        self.counts = [0, 0, 0]        # collections by generation
        self.longest = [0.0, 0.0, 0.0]  # s, by generation
        self.slow_count = 0
        self.installed = False

    def __call__(self, phase: str, info: dict) -> None:
        """The ``gc.callbacks`` entry: ``phase`` 'start' or 'stop', ``info['generation']``."""
        if phase == 'start':
            self._started = self._clock()
            return
        if self._started is None:     # installed during a collection
            return
        took = self._clock() - self._started
        self._started = None
        gen = int(info.get('generation', 2))
        gen = min(max(gen, 0), 2)
        self.counts[gen] += 1
        self.longest[gen] = max(self.longest[gen], took)
        if took > self.slow:
            self.slow_count += 1
            if self._on_slow is not None:
                self._on_slow(gen, took)

    def install(self) -> 'PauseMonitor':
        if not self.installed:
            gc.callbacks.append(self)
            self.installed = True
        return self

    def uninstall(self) -> None:
        if self.installed:
            gc.callbacks.remove(self)
            self.installed = False

    def summary(self) -> dict:
        """Counts and the longest pause [ms] by generation, and the slow ones."""
        return {'gc_collections': list(self.counts),
                'gc_longest_ms': [round(t * 1e3, 3) for t in self.longest],
                'gc_slow': self.slow_count}
