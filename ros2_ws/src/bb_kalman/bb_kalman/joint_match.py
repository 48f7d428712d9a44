"""Which ``/joint_states`` reading the model filter uses for an IMU sample, and when (no rclpy).

The model filter (:class:`bb_kalman.model_kalman.ModelKalman`) steps once per IMU sample and
takes the encoders' angle as a measurement. The two sensors reach the estimator by different
paths, so the reading of a sample may come before it or after it:

- an IMU sample of stamp ``t`` takes the newest reading not used yet with a stamp at or before
  ``t`` and at most ``max_age`` older (:meth:`JointMatcher.for_sample`), with its age
  ``t - t_reading``: 0 where both are stamped with one instant (the simulated sensors), up to a
  sample period on a robot whose encoder driver stamps with its own clock;
- a reading that arrives after the filter stepped past its stamp (its sample did not wait for
  it) is used then, on the filter's newest state, with its age against that sample
  (:meth:`JointMatcher.add` returns it; ``ModelKalman.late_wheel_angle``), if it is newer than
  every reading used and within ``max_age``; an older one is only kept;
- a reading newer than the filter's newest sample waits for the next sample.

So no sample waits for its reading (in real time a wait puts the encoder's path in series with
the IMU's on the way to the controller), and no reading is used twice or out of order.
``has`` and ``flowing`` serve the estimator node's optional wait (``joint_state_wait``), which
makes a lockstep run's order of arrival irrelevant: every sample is then stepped with its own
reading, as the batch path does.

Stamps are integer nanoseconds.
"""

from __future__ import annotations

MAX_AGE_NS = 25_000_000
"""ns: a reading older than this (5 sample periods at 200 Hz) against the sample is not used."""
HISTORY = 64
"""Readings kept by stamp."""
RESET_JUMP_NS = 1_000_000_000
"""A stamp this much older than the newest: a new sim episode or a replay (start again)."""


class JointMatcher:
    """Encoder readings by stamp, matched to the filter's IMU samples (module docstring)."""

    def __init__(self, max_age_ns: int = MAX_AGE_NS, history: int = HISTORY):
        if not (isinstance(max_age_ns, int) and max_age_ns >= 0):
            raise ValueError(f'max_age_ns must be an int >= 0, got {max_age_ns!r}')
        if not (isinstance(history, int) and history >= 1):
            raise ValueError(f'history must be an int >= 1, got {history!r}')
        self.max_age_ns = max_age_ns
        self.history = history
        self.reset()

    def reset(self) -> None:
        """Forget every reading and sample (a new episode)."""
        self._readings: dict[int, float] = {}     # stamp -> angle, in order of arrival
        self.newest_ns: int | None = None         # the newest reading's stamp
        self.used_ns: int | None = None           # the newest reading the filter took
        self.sample_ns: int | None = None         # the filter's newest sample

    def add(self, t_ns: int, phi: float) -> tuple[float, float] | None:
        """A reading of stamp ``t_ns``. Returns ``(phi, age_s)`` to use at once on the filter's
        newest sample (a late reading), or None (kept for a sample to come, or not usable)."""
        if self.newest_ns is not None and t_ns < self.newest_ns - RESET_JUMP_NS:
            self.reset()                          # stamps jumped back: a new start
        self._readings[t_ns] = phi
        while len(self._readings) > self.history:
            del self._readings[next(iter(self._readings))]
        if self.newest_ns is None or t_ns > self.newest_ns:
            self.newest_ns = t_ns
        s = self.sample_ns
        if s is None or t_ns > s or (self.used_ns is not None and t_ns <= self.used_ns) \
                or s - t_ns > self.max_age_ns:
            return None
        self.used_ns = t_ns
        return phi, (s - t_ns) * 1e-9

    def has(self, t_ns: int) -> bool:
        """Whether the reading of exactly ``t_ns`` is here."""
        return t_ns in self._readings

    def flowing(self, t_ns: int, timeout_ns: int) -> bool:
        """Whether readings flow at sample ``t_ns``: the newest is at most ``timeout_ns`` old
        (and not from a later episode)."""
        n = self.newest_ns
        return n is not None and t_ns - n <= timeout_ns and t_ns >= n - RESET_JUMP_NS

    def for_sample(self, t_ns: int) -> tuple[float, float] | None:
        """The filter steps to sample ``t_ns``: ``(phi, age_s)`` of the newest unused reading at
        or before it and at most ``max_age`` older, or None (the sample goes without)."""
        if self.sample_ns is not None and t_ns < self.sample_ns - RESET_JUMP_NS:
            self.reset()
        self.sample_ns = t_ns
        used = self.used_ns
        for ts in reversed(self._readings):          # newest first (stamps arrive in order)
            if ts > t_ns:
                continue
            if (used is not None and ts <= used) or t_ns - ts > self.max_age_ns:
                return None
            self.used_ns = ts
            return self._readings[ts], (t_ns - ts) * 1e-9
        return None
