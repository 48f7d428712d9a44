"""Wheel encoder model: an edge counter on a quadrature encoder, and a windowed speed estimate.

Pure Python + numpy (no rclpy), deterministic (nothing random).

Counting. Let ``u = angle * counts_per_rev / (2 pi)`` be the wheel angle in ticks. A counter
counts +1 when an edge is passed going forward and -1 when one is passed going backward; it
never rounds the absolute angle. Which edges it sees depends on the decoding:

- full quadrature (every edge of A and B, 2248 counts per wheel revolution on the report's
  motor): an edge at every integer ``u``, counted in both directions, so the count is always
  ``floor(u)`` (``reverse_edge_offset = 0``);
- the report's decoding (an interrupt on the RISING edge of channel A only; +1 if B is high, else
  -1: 562 counts/rev). Going forward A rises at every integer ``u = n``: +1. Going backward A
  rises where it fell going forward, half a cycle further on, at ``u = n + 1/2``: -1. So the
  counter steps up at integers and down at half-integers (``reverse_edge_offset = 0.5``). Over
  a travel of whole ticks the count is right, but a wheel that turns back between the two
  edges is miscounted: dithering across ``n + 1/2`` (say 0.4 -> 0.6 -> 0.4 ticks) loses one
  count per swing, dithering across ``n`` gains one. The count can drift; that is what the
  report's decoder does.

Between two samples the motion is taken as monotonic (edges passed by a reversal inside one
sample interval are not seen). With ``d = reverse_edge_offset``::

    forward  (u1 > u0):  count += floor(u1) - floor(u0)                 # integers in (u0, u1]
    backward (u1 < u0):  count -= floor(u0 - d) - floor(u1 - d)         # n + d in (u1, u0]

The first sample initialises the counter to ``floor(u)`` (the counter's zero is the joint's
zero: the sim starts its joints at 0 rad).

Speed. ``speed_k = (count_k - count_{k-W}) * 2 pi / counts_per_rev / (t_k - t_{k-W})`` over the
last ``W = speed_window`` sample intervals (the report: 10 loop iterations, eq. 41); until W
intervals have been seen, over all the intervals since the first sample; 0 at the first sample.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

#: The report's decoding: rising edges of channel A only (section 5.5).
DEFAULT_COUNTS_PER_REV = 562
#: Where the edge counted going backward sits within a tick [ticks]: 0.5 for the report's
#: rising-edge-of-A decoding, 0 for full quadrature (2248 counts/rev).
DEFAULT_REVERSE_EDGE_OFFSET = 0.5
#: Speed over this many sample intervals (the report: 10 loop iterations).
DEFAULT_SPEED_WINDOW = 10


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
    """``counts_per_rev`` (>= 1, counts per wheel revolution), ``reverse_edge_offset``
    [ticks, 0 <= d < 1] and ``speed_window`` (>= 1 sample intervals)."""

    counts_per_rev: int = DEFAULT_COUNTS_PER_REV
    reverse_edge_offset: float = DEFAULT_REVERSE_EDGE_OFFSET
    speed_window: int = DEFAULT_SPEED_WINDOW

    def __post_init__(self) -> None:
        if (isinstance(self.counts_per_rev, bool) or int(self.counts_per_rev) != self.counts_per_rev
                or self.counts_per_rev < 1):
            raise ValueError(f'counts_per_rev must be an integer >= 1, got {self.counts_per_rev!r}')
        d = float(self.reverse_edge_offset)
        if not math.isfinite(d) or not 0.0 <= d < 1.0:
            raise ValueError(f'reverse_edge_offset must be in [0, 1) ticks, '
                             f'got {self.reverse_edge_offset!r}')
        if (isinstance(self.speed_window, bool) or int(self.speed_window) != self.speed_window
                or self.speed_window < 1):
            raise ValueError(f'speed_window must be an integer >= 1, got {self.speed_window!r}')
        object.__setattr__(self, 'counts_per_rev', int(self.counts_per_rev))
        object.__setattr__(self, 'reverse_edge_offset', d)
        object.__setattr__(self, 'speed_window', int(self.speed_window))

    @property
    def tick(self) -> float:
        """One count [rad]."""
        return 2.0 * math.pi / self.counts_per_rev


class WindowedSpeed:
    """The report's eq. 41 over a window: speed from the count difference over the last ``window``
    sample intervals (all of them while fewer exist; 0 at the first sample).

    Used by :class:`EncoderModel` and by the GPIO encoder driver (``bb_hardware``), so a real
    encoder's speed is estimated exactly as the simulated one's.
    """

    def __init__(self, window: int, tick: float):
        self.tick = float(tick)
        self._history: collections.deque = collections.deque(maxlen=int(window) + 1)

    def reset(self) -> None:
        self._history.clear()

    def update(self, time: float, counts) -> np.ndarray:
        """Speed [rad/s] per channel after ``counts`` (integers) at ``time`` [s]."""
        return np.array(self.speeds(time, [int(c) for c in counts]), dtype=float)

    def speeds(self, time: float, counts: list) -> list:
        """:meth:`update` with ``counts`` a list of Python ints, the speeds a list of floats."""
        time = float(time)
        history = self._history
        history.append((time, counts))
        t0, c0 = history[0]
        elapsed = time - t0
        if elapsed > 0.0:
            tick = self.tick
            return [(c - b) * tick / elapsed for c, b in zip(counts, c0)]   # eq. 41
        return [0.0] * len(counts)


class EncoderModel:
    """Encoders of ``n`` wheels: call :meth:`update` once per sample with the true angles."""

    def __init__(self, config: EncoderConfig | None = None, n: int = 2):
        self.config = config or EncoderConfig()
        if n < 1:
            raise ValueError(f'n (number of wheels) must be >= 1, got {n}')
        self.n = int(n)
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next sample initialises the counters again."""
        self._counts: list | None = None     # Python ints, one per wheel
        self._u: list | None = None          # the last angles in ticks
        self._tick = self.config.tick
        self._speed = WindowedSpeed(self.config.speed_window, self._tick)
        self._time = 0.0

    @property
    def counts(self) -> np.ndarray | None:
        """The counters (int64, one per wheel; None before the first sample)."""
        return None if self._counts is None else np.array(self._counts, dtype=np.int64)

    def _angles(self, angles) -> list:
        """``angles`` as ``n`` finite floats (ValueError otherwise)."""
        a = None
        if isinstance(angles, (tuple, list)) and len(angles) == self.n:
            try:
                a = list(map(float, angles))
            except (TypeError, ValueError):
                pass
        if a is None:
            arr = np.asarray(angles, dtype=float).reshape(-1)
            if arr.shape != (self.n,):
                raise ValueError(f'angles must have {self.n} elements, got {arr.size}')
            a = arr.tolist()
        if not all(map(math.isfinite, a)):
            raise ValueError(f'angles must be finite, got {a}')
        return a

    def update(self, angles, dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Count the edges passed since the last sample and estimate the speeds.

        Parameters
        ----------
        angles : array_like, shape (n,)
            True wheel joint angles [rad] (relative to the body, as the sim gives them).
        dt : float or None
            Time since the previous sample [s], > 0; ignored (may be None) on the first sample.

        Returns
        -------
        position : ndarray, shape (n,)
            Counted angle ``count * 2 pi / counts_per_rev`` [rad].
        velocity : ndarray, shape (n,)
            Windowed speed estimate [rad/s].
        """
        position, velocity = self.read(angles, dt)
        return np.array(position), np.array(velocity)

    def read(self, angles, dt: float | None = None) -> tuple[tuple, list]:
        """:meth:`update` with the results as plain floats: ``(position, velocity)``, ``n``
        floats each (the batch path's per-sample call; the same numbers)."""
        tick = self._tick
        u = [v / tick for v in self._angles(angles)]
        floor = math.floor
        if self._counts is None:
            counts = [floor(x) for x in u]
            self._time = 0.0
        else:
            if dt is None or not 0.0 < float(dt) < math.inf:         # NaN fails it too
                raise ValueError(f'dt must be finite and > 0 s after the first sample, got {dt!r}')
            d = self.config.reverse_edge_offset
            counts = [c + (floor(x) - floor(x0) if x > x0             # integers in (u0, u]
                           else floor(x - d) - floor(x0 - d))          # -(n + d in (u, u0])
                      for c, x, x0 in zip(self._counts, u, self._u)]
            self._time += float(dt)
        self._counts = counts
        self._u = u
        velocity = self._speed.speeds(self._time, counts)
        return tuple([c * tick for c in counts]), velocity
