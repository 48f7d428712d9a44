"""Latency compensation: the controller's state carried forward to the time its command acts.

Pure Python and numpy (no rclpy). In lockstep the sim waits for each answer, so a command acts
at the stamp of the sample it answers. Live (real time, a real robot) it does not: the sample
passes the IMU node, the estimator and the controller, each a process that must be scheduled,
and the command acts only when the controller has computed it. Measured on the batch path
(docs/control.md, "Latency"): LQR on the report's filter falls with two sample periods (10 ms)
of loop latency, PID with one; a loaded 2-core machine has more than that often.

So the controller measures the age of each estimate when it steps (its clock minus the sample
stamp; sim time with the sim, the system clock on a robot) and, when the estimate is at least
half a period old, carries the state it controls forward by that many periods with the
linearised model (zero-order hold at the control period), using the voltages it sent in that
time (:class:`CommandHistory`). With the ages measured the loop behaves as without the latency
(the undelayed design), as long as the model holds. In lockstep the age is 0 and nothing
changes.
"""

from __future__ import annotations

import collections
import math

import numpy as np

HISTORY = 64           # commands kept (0.32 s at 200 Hz)


class CommandHistory:
    """The voltages the controller sent, with the time each was sent [s], newest last."""

    def __init__(self, maxlen: int = HISTORY):
        self._items: collections.deque = collections.deque(maxlen=maxlen)

    def clear(self) -> None:
        self._items.clear()

    def add(self, t: float, voltage: float) -> None:
        """Voltage ``voltage`` [V] sent at time ``t`` [s]; a time before the newest clears the
        history first (the clock went back: a reset, a replay)."""
        if self._items and t < self._items[-1][0]:
            self._items.clear()
        self._items.append((float(t), float(voltage)))

    def in_effect(self, t: float) -> float:
        """The voltage acting at time ``t`` [s]: the newest sent at or before it (1 ns
        tolerance), 0 before the first (the motors start at rest)."""
        for sent, voltage in reversed(self._items):
            if sent <= t + 1e-9:
                return voltage
        return 0.0


class LatencyPredictor:
    """Carries ``[x, x_dot, theta, theta_dot]`` forward over whole control periods.

    Parameters
    ----------
    ad, bd : array_like
        The linearised model at the control period (zero-order hold): ``x[k+1] = ad x[k] +
        bd u[k]``, ``ad`` 4x4, ``bd`` 4 values.
    period : float
        The control period [s].
    """

    def __init__(self, ad, bd, period: float):
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f'period must be > 0 s, got {period!r}')
        self.ad = np.asarray(ad, dtype=float).reshape(4, 4)
        self.bd = np.asarray(bd, dtype=float).reshape(4)
        self.period = float(period)

    def periods(self, t_sample: float, now: float | None, most: float) -> int:
        """Whole periods between the sample at ``t_sample`` and ``now`` [s] (rounded); 0 when
        ``now`` is None, not later, or more than ``most`` [s] later (an estimate that old is
        stale: the controller cuts instead)."""
        if now is None:
            return 0
        age = now - t_sample
        if not (math.isfinite(age) and 0.0 < age <= most + 1e-9):
            return 0
        return int(round(age / self.period))

    def predict(self, state, t_sample: float, periods: int, history: CommandHistory) -> list:
        """``state`` at ``t_sample`` carried ``periods`` periods forward, with the voltage in
        effect at the start of each period (``history``)."""
        x = np.asarray(state, dtype=float).reshape(4)
        for j in range(periods):
            x = self.ad @ x + self.bd * history.in_effect(t_sample + j * self.period)
        return [float(v) for v in x]
