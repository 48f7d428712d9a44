"""Wheel encoder model: an edge counter on a quadrature encoder, and a windowed speed estimate.

Pure Python + numpy (no rclpy), deterministic (nothing random).

Counting. Let ``u = angle * counts_per_rev / (2 pi)`` be the wheel angle in ticks. A counter
counts +1 when an edge is passed going forward and -1 when one is passed going backward; it
never rounds the absolute angle. Which positions the edges sit at depends on the decoding:

- full quadrature (every edge of A and B, 2248 counts per wheel revolution on the seed's
  motor): one edge at every integer ``u``, counted in both directions, so the count is
  ``floor(u)`` whatever the direction (``hysteresis = 0``);
- the seed's decoding (rising edges of A only, direction from B: 562 counts/rev): going
  forward the count steps up when ``u`` passes an integer ``n`` (A rises there); going backward
  A rises where it fell going forward, half a cycle further on, so the count steps down to ``n``
  when ``u`` falls below ``n + 1 - 0.5``. That is a dead band of half a tick
  (``hysteresis = 0.5``): the count after a direction change lags the angle.

Between samples the motion is taken as monotonic, so the count after a sample is the previous
count clipped to what is consistent with the new angle::

    floor(u) <= count <= floor(u + hysteresis)        (count = clip(count, lo, hi))

The first sample initialises the counter to ``floor(u)`` (the counter's zero is the joint's
zero: the sim starts its joints at 0 rad).

Speed. ``speed_k = (count_k - count_{k-W}) * 2 pi / counts_per_rev / (t_k - t_{k-W})`` over the
last ``W = speed_window`` sample intervals (the seed: 10 loop iterations, eq. 41); until W
intervals have been seen, over all the intervals since the first sample; 0 at the first sample.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

#: The seed's decoding: rising edges of channel A only (section 5.5).
DEFAULT_COUNTS_PER_REV = 562
#: Dead band of the one-edge decoding [ticks] (0 for full quadrature, 2248 counts/rev).
DEFAULT_HYSTERESIS = 0.5
#: Speed over this many sample intervals (the seed: 10 loop iterations).
DEFAULT_SPEED_WINDOW = 10


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
    """``counts_per_rev`` (>= 1, counts per wheel revolution), ``hysteresis`` [ticks, 0 <= h < 1]
    and ``speed_window`` (>= 1 sample intervals)."""

    counts_per_rev: int = DEFAULT_COUNTS_PER_REV
    hysteresis: float = DEFAULT_HYSTERESIS
    speed_window: int = DEFAULT_SPEED_WINDOW

    def __post_init__(self) -> None:
        if (isinstance(self.counts_per_rev, bool) or int(self.counts_per_rev) != self.counts_per_rev
                or self.counts_per_rev < 1):
            raise ValueError(f'counts_per_rev must be an integer >= 1, got {self.counts_per_rev!r}')
        h = float(self.hysteresis)
        if not math.isfinite(h) or not 0.0 <= h < 1.0:
            raise ValueError(f'hysteresis must be in [0, 1) ticks, got {self.hysteresis!r}')
        if (isinstance(self.speed_window, bool) or int(self.speed_window) != self.speed_window
                or self.speed_window < 1):
            raise ValueError(f'speed_window must be an integer >= 1, got {self.speed_window!r}')
        object.__setattr__(self, 'counts_per_rev', int(self.counts_per_rev))
        object.__setattr__(self, 'hysteresis', h)
        object.__setattr__(self, 'speed_window', int(self.speed_window))

    @property
    def tick(self) -> float:
        """One count [rad]."""
        return 2.0 * math.pi / self.counts_per_rev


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
        self.counts: np.ndarray | None = None
        self._history: collections.deque = collections.deque(maxlen=self.config.speed_window + 1)
        self._time = 0.0

    def _ticks(self, angles: np.ndarray) -> np.ndarray:
        return angles / self.config.tick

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
        a = np.asarray(angles, dtype=float).reshape(-1)
        if a.shape != (self.n,):
            raise ValueError(f'angles must have {self.n} elements, got {a.size}')
        if not np.all(np.isfinite(a)):
            raise ValueError(f'angles must be finite, got {a.tolist()}')
        u = self._ticks(a)
        lo = np.floor(u)
        if self.counts is None:
            self.counts = lo.astype(np.int64)
            self._time = 0.0
        else:
            if dt is None or not math.isfinite(float(dt)) or float(dt) <= 0.0:
                raise ValueError(f'dt must be finite and > 0 s after the first sample, got {dt!r}')
            hi = np.floor(u + self.config.hysteresis)
            # floor(u) <= count <= floor(u + h): edges passed forward / backward since last time
            self.counts = np.clip(self.counts, lo, hi).astype(np.int64)
            self._time += float(dt)
        self._history.append((self._time, self.counts.copy()))
        t0, c0 = self._history[0]
        elapsed = self._time - t0
        if elapsed > 0.0:
            velocity = (self.counts - c0) * self.config.tick / elapsed   # eq. 41
        else:
            velocity = np.zeros(self.n)
        return self.counts * self.config.tick, velocity
