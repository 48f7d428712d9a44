"""PID on the tilt, with anti-windup, output saturation and an optional outer loop.

Pure Python. Units: the output is a motor voltage [V] (same as the LQR, so the two controllers
are interchangeable), saturated to +-``output_limit``; gains are V/rad, V/(rad/s), V/(rad s).

Control law (``e = theta - theta_ref``)::

    theta_ref = -clamp(k_x (x - x_ref) + k_v x_dot, -max_tilt_ref, max_tilt_ref)  (outer loop)
    u         = kp e + kd theta_dot + ki I                                       (inner loop)
    I        += e dt, only while u is not saturated in the direction of e; |I| <= i_limit

- the derivative acts on the measured, bias-corrected gyro rate ``theta_dot``, never on a
  differentiated angle (no derivative kick, no amplified quantisation noise);
- the integral is clamped to the symmetric range ``[-i_limit, i_limit]``. The report's sketch
  wrote ``constrain(summation + tilt*dt, 40, 40)``, whose lower and upper bounds are both 40:
  the "integral" is pinned at +40 whatever the tilt, i.e. a constant offset ``40 ki``;
- outer loop (``k_x, k_v > 0``): a robot running forward gets a negative (backward) tilt
  set-point, which the inner loop reaches by accelerating forward first, then braking. With
  ``k_x = k_v = 0`` it is a plain tilt PID.
"""

from __future__ import annotations

import dataclasses
import math


@dataclasses.dataclass
class PidGains:
    """Gains and limits of :class:`TiltPid` (see the module docstring for the law)."""

    kp: float
    ki: float
    kd: float
    i_limit: float
    output_limit: float
    k_x: float = 0.0
    k_v: float = 0.0
    max_tilt_ref: float = 0.1

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f'PID {f.name} must be a number, got {value!r}')
            if not math.isfinite(value):
                raise ValueError(f'PID {f.name} must be finite, got {value!r}')
            if value < 0:
                raise ValueError(f'PID {f.name} must be >= 0, got {value!r}')
            setattr(self, f.name, float(value))
        if self.output_limit <= 0:
            raise ValueError(f'PID output_limit must be > 0, got {self.output_limit!r}')


def _clamp(value: float, limit: float) -> float:
    return min(limit, max(-limit, value))


class TiltPid:
    """The tilt PID. ``update(...)`` once per sample with the sample period ``dt`` [s]."""

    def __init__(self, gains: PidGains):
        self.gains = gains
        self.integral = 0.0      # integral of the tilt error, rad s
        self.x_ref = 0.0         # position the outer loop holds, m
        self.saturated = False
        self.last_output = 0.0

    def reset(self, x_ref: float = 0.0) -> None:
        """Integral to zero; the outer loop holds position ``x_ref`` [m] from now on."""
        self.integral = 0.0
        self.x_ref = float(x_ref)
        self.saturated = False
        self.last_output = 0.0

    def tilt_reference(self, x: float, x_dot: float) -> float:
        """The outer loop's tilt set-point [rad] for travel ``x`` [m] and speed ``x_dot`` [m/s]."""
        g = self.gains
        return -_clamp(g.k_x * (x - self.x_ref) + g.k_v * x_dot, g.max_tilt_ref)

    def _unsaturated(self, error: float, theta_dot: float) -> float:
        g = self.gains
        return g.kp * error + g.kd * theta_dot + g.ki * self.integral

    def update(self, theta: float, theta_dot: float, dt: float,
               x: float = 0.0, x_dot: float = 0.0) -> float:
        """Voltage [V] for tilt ``theta`` [rad], gyro rate ``theta_dot`` [rad/s] after ``dt`` [s].

        Raises ``ValueError`` for a negative or non-finite ``dt``.
        """
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f'dt must be finite and >= 0 s, got {dt!r}')
        g = self.gains
        error = theta - self.tilt_reference(x, x_dot)
        u = self._unsaturated(error, theta_dot)
        # Anti-windup (conditional integration): integrate unless the output is saturated
        # and the error would push it further into saturation.
        pushing_out = abs(u) >= g.output_limit and (error * u) > 0
        if g.ki > 0 and not pushing_out:
            self.integral = _clamp(self.integral + error * dt, g.i_limit)   # I += e dt
            u = self._unsaturated(error, theta_dot)
        self.saturated = abs(u) > g.output_limit
        self.last_output = _clamp(u, g.output_limit)
        return self.last_output

    def initialize_from_output(self, u: float, state) -> float:
        """Bumpless transfer: set the integral so that the output for this state equals ``u``.

        ``state`` is ``[x, x_dot, theta, theta_dot]`` (m, m/s, rad, rad/s). Returns the
        residual ``u - output`` that the integral could not absorb (``ki = 0`` or the clamp at
        ``i_limit``); the caller blends that residual out.
        """
        x, x_dot, theta, theta_dot = (float(v) for v in state)
        g = self.gains
        error = theta - self.tilt_reference(x, x_dot)
        self.integral = 0.0
        if g.ki > 0:
            self.integral = _clamp((u - g.kp * error - g.kd * theta_dot) / g.ki, g.i_limit)
        out = _clamp(self._unsaturated(error, theta_dot), g.output_limit)
        self.last_output = out
        return u - out
