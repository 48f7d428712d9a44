"""Loop timing seen from the simulator: how long each sample waits for its answer (no rclpy).

The sim publishes sample k (``/clock``, ``/sim/*``) and the graph answers with a ``/wheel_pwm``.
``/wheel_pwm`` carries no stamp, so, as the benchmarks define it, the answer to sample k is the
first ``/wheel_pwm`` that arrives after sample k was published and before sample k+1 is; a sample
with no such message is *missed*. The latency is the wall (monotonic) time from just before the
sample's publication to that arrival.

:class:`LoopTiming` is told both events (from two threads: the sim thread publishes, the
executor thread receives) and keeps:

- cumulative counts: ``samples`` (finished), ``answered``, ``missed``;
- the latencies since the last :meth:`window` call (the newest :data:`WINDOW_MAX` of them),
  summarised there (p50, p99, max in ms);
- optionally, a CSV file with one line per finished sample:
  ``stamp_ns,published_ns,answered_ns`` (sim stamp; monotonic ns; empty when missed), for a
  benchmark to compute exact percentiles over any window.
"""

from __future__ import annotations

import collections
import threading

import numpy as np

CSV_HEADER = 'stamp_ns,published_ns,answered_ns\n'
WINDOW_MAX = 100_000
"""Latencies kept between two :meth:`LoopTiming.window` calls (8 min at 200 Hz)."""


class LoopTiming:
    """Per-sample answer latency (see module docstring); ``log_path`` '' or None: no file."""

    def __init__(self, log_path: str | None = None):
        self._lock = threading.Lock()
        self._pub_ns: int | None = None
        self._stamp_ns: int | None = None
        self._answer_ns: int | None = None
        self._window: collections.deque = collections.deque(maxlen=WINDOW_MAX)
        self._window_missed = 0
        self.samples = 0
        self.answered_count = 0
        self._file = open(log_path, 'w', encoding='ascii') if log_path else None
        if self._file:
            self._file.write(CSV_HEADER)

    def _finish(self) -> None:
        """Close the open sample (lock held)."""
        if self._pub_ns is None:
            return
        self.samples += 1
        ans = self._answer_ns
        if ans is not None:
            self.answered_count += 1
            self._window.append((ans - self._pub_ns) * 1e-6)
        else:
            self._window_missed += 1
        if self._file:
            self._file.write(f'{self._stamp_ns},{self._pub_ns},{"" if ans is None else ans}\n')
        self._pub_ns = None
        self._answer_ns = None

    def published(self, now_ns: int, stamp_ns: int) -> None:
        """Sample ``stamp_ns`` is about to be published at monotonic time ``now_ns``; the
        previous sample is finished (answered or missed)."""
        with self._lock:
            self._finish()
            self._pub_ns = int(now_ns)
            self._stamp_ns = int(stamp_ns)

    def answered(self, now_ns: int) -> None:
        """A ``/wheel_pwm`` arrived at ``now_ns``: the answer of the open sample if it is the
        first since its publication."""
        with self._lock:
            if self._pub_ns is not None and self._answer_ns is None and now_ns >= self._pub_ns:
                self._answer_ns = int(now_ns)

    def window(self) -> dict:
        """Figures since the last call (``n`` answered, ``missed``, ``p50_ms``, ``p99_ms``,
        ``max_ms``; NaN-free: None when nothing was answered) and the cumulative counts."""
        with self._lock:
            lat, missed = list(self._window), self._window_missed
            self._window.clear()
            self._window_missed = 0
            counts = dict(samples=self.samples, answered=self.answered_count,
                          missed=self.samples - self.answered_count)
        out = dict(n=len(lat), missed=missed, p50_ms=None, p99_ms=None, max_ms=None)
        if lat:
            a = np.asarray(lat)
            out.update(p50_ms=round(float(np.percentile(a, 50)), 4),
                       p99_ms=round(float(np.percentile(a, 99)), 4),
                       max_ms=round(float(a.max()), 4))
        out['total'] = counts
        return out

    def close(self) -> None:
        """Finish the open sample and close the file (idempotent)."""
        with self._lock:
            self._finish()
            if self._file:
                self._file.close()
                self._file = None


class Wake:
    """A wake-up of the sim thread by the executor's callbacks: ``threading.Event``'s
    ``set``/``clear`` and a ``wait`` that also clears, on one lock (held while not set)
    instead of the Event's condition variable: a ``set`` and a woken ``wait`` cost a few
    C calls, not a Python condition's per-wait lock and waiter list (one of each per sample)."""

    __slots__ = ('_lock',)

    def __init__(self):
        self._lock = threading.Lock()
        self._lock.acquire()          # held: not set

    def set(self) -> None:
        try:
            self._lock.release()
        except RuntimeError:          # already set
            pass

    def clear(self) -> None:
        self._lock.acquire(blocking=False)

    def is_set(self) -> bool:
        return not self._lock.locked()

    def wait_clear(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s until set, then clear; True if it was set."""
        return self._lock.acquire(timeout=max(timeout, 0.0))


def read_log(path: str) -> list[tuple[int, int, int | None]]:
    """The rows of a timing CSV: ``(stamp_ns, published_ns, answered_ns or None)``."""
    rows = []
    with open(path, encoding='ascii') as f:
        header = f.readline()
        if header != CSV_HEADER:
            raise ValueError(f'{path}: not a loop timing log (header {header!r})')
        for line in f:
            s, p, a = line.rstrip('\n').split(',')
            rows.append((int(s), int(p), int(a) if a else None))
    return rows


def latencies_ms(rows) -> list[float]:
    """Latencies [ms] of the answered rows."""
    return [(a - p) * 1e-6 for _, p, a in rows if a is not None]


class Pacer:
    """Real-time pacing: sim time runs ``factor`` times as fast as the wall clock.

    The reference ``(wall, sim_ns)`` is where the pace started; sim time ``sim_ns`` is due at
    wall time ``wall0 + (sim_ns - sim0) / factor``. A sim up to ``behind_max`` wall seconds
    behind catches up (it does not wait); one further behind (its process did not get a core,
    an overloaded machine) does not: the reference restarts there and sim time *slips*, as a
    simulator's real-time factor drops when it cannot keep up. Catching up a long stall would
    publish its samples in a burst, which no sensor does: the nodes downstream would take them
    late, out of step with each other (the shorter path's first), and a controller would see
    its estimate grow stale in sim time although nothing of the robot's was late.
    ``slips`` and ``slipped_s`` count them. ``factor`` 0: as fast as possible (never waits).
    """

    SLEEP_MIN = 2e-4     # s: shorter waits are not slept
    BEHIND_MAX = 0.005   # s: further behind, the reference restarts (a 200 Hz sample period)

    def __init__(self, factor: float = 1.0, wall: float = 0.0, sim_ns: int = 0,
                 behind_max: float = BEHIND_MAX):
        if not factor >= 0.0:
            raise ValueError(f'factor must be >= 0, got {factor!r}')
        if not behind_max > 0.0:
            raise ValueError(f'behind_max must be > 0 s, got {behind_max!r}')
        self.factor = float(factor)
        self.behind_max = float(behind_max)
        self.slips = 0
        self.slipped_s = 0.0
        self.restart(wall, sim_ns)

    def restart(self, wall: float, sim_ns: int) -> None:
        """Pace from here: sim time ``sim_ns`` [ns] is at wall time ``wall`` [s]."""
        self.wall0, self.sim0_ns = wall, sim_ns

    def set_factor(self, factor: float, wall: float, sim_ns: int) -> None:
        """A new pace from here on (the reference restarts when it changes)."""
        if factor != self.factor:
            self.factor = float(factor)
            self.restart(wall, sim_ns)

    def sim_ns_at(self, wall: float) -> int | None:
        """The sim time [ns] due at wall time ``wall`` (None at ``factor`` 0: no pace)."""
        if self.factor <= 0.0:
            return None
        return self.sim0_ns + int(round((wall - self.wall0) * self.factor * 1e9))

    def delay(self, wall: float, sim_ns: int) -> float:
        """Wall seconds to wait at ``wall`` until sim time ``sim_ns`` is due (0: none)."""
        if self.factor <= 0.0:
            self.restart(wall, sim_ns)
            return 0.0
        ahead = self.wall0 + (sim_ns - self.sim0_ns) * 1e-9 / self.factor - wall
        if ahead > self.SLEEP_MIN:
            return ahead
        if ahead < -self.behind_max:
            self.slips += 1
            self.slipped_s -= ahead
            self.restart(wall, sim_ns)
        return 0.0
