"""The report's 2-state tilt Kalman filter (chapter 3.4), in radians (no rclpy).

State ``x = [theta, b]'``: tilt [rad] (pitch about +y, top forward positive) and gyro bias
[rad/s]. The gyro rate ``u`` [rad/s] is the input, the accelerometer pitch ``z`` [rad] the
measurement:

    x_k = A x_{k-1} + B u_k,   A = [[1, -dt], [0, 1]],  B = [dt, 0]'      (eq. 25)
    z_k = H x_k + v_k,         H = [1, 0]                                 (eq. 26)

Q is given *per second* and integrated over the step, as the report's Arduino sketch does
(``P_00 += dt*(... + Q_angle)``, ``P_11 += Q_gyro*dt``): ``Q_k = diag(q_angle, q_bias) * dt``.
R is per sample.

Two implementations of the same filter:

- :class:`TiltKalman`: the expanded scalar form the report runs on the Arduino (its ``KF()``
  function translated line by line, plain floats; the nodes use this one);
- :class:`TiltKalmanMatrix`: the textbook matrix form (eqs. 12-16) with numpy, the reference a
  test holds the scalar form to (equal to 1e-12 over long random runs).

Units. The report tuned in degrees: ``Q_angle = 0.03 deg^2/s``, ``Q_gyro = 0.01 (deg/s)^2/s``,
``R = 0.05 deg^2``. Working in radians scales every angle (and rate) by ``c = pi/180``, so every
covariance by ``c^2``. Scaling ``P0``, ``Q`` and ``R`` all by ``c^2`` leaves the gain unchanged:
in ``K = P H' (H P H' + R)^-1`` the factor cancels, and the predicted ``P = A P A' + Q dt`` stays
``c^2`` times the degree one, step after step. So the radian filter with the converted tuning
(:data:`DEFAULT_Q_ANGLE` etc.) produces exactly ``c`` times the degree filter's output, with the
same gains; only the ratios Q/R and P0/R shape the filter.
"""

from __future__ import annotations

import math

import numpy as np

from bb_kalman.estimator import (
    DEFAULT_INIT_MAX_RATE_STD, DEFAULT_INIT_SAMPLES, TiltEstimator, _positive)

DEG2 = (math.pi / 180.0) ** 2
"""rad^2 per deg^2: the factor that converts the report's degree tuning to radians."""

REPORT_Q_ANGLE_DEG = 0.03   # deg^2/s   (sketch: #define Q_angle 0.03)
REPORT_Q_GYRO_DEG = 0.01    # (deg/s)^2/s (sketch: #define Q_gyro 0.01)
REPORT_R_DEG = 0.05         # deg^2     (sketch: #define R 0.05; measured 0.0527 in section 3.4.6)
REPORT_P0_CASE1_DEG = 10.0  # case 1 (Figure 8): zero state, large P0
REPORT_P0_CASE2_DEG = 0.05  # case 2 (Figure 9): good initial state, small P0
REPORT_P0_SKETCH_DEG = 5.0  # the sketch's P_00 = P_11 = 5 with a good initial state

DEFAULT_Q_ANGLE = REPORT_Q_ANGLE_DEG * DEG2   # rad^2/s
DEFAULT_Q_BIAS = REPORT_Q_GYRO_DEG * DEG2     # (rad/s)^2/s
DEFAULT_R = REPORT_R_DEG * DEG2               # rad^2
DEFAULT_P0 = REPORT_P0_SKETCH_DEG * DEG2      # rad^2 (both diagonal entries of P0)


class TiltKalman(TiltEstimator):
    """The report's Kalman filter in the expanded scalar form of its ``KF()`` (radians).

    Parameters
    ----------
    q_angle : float
        Process noise of the angle, per second [rad^2/s] (``Q_angle``).
    q_bias : float
        Process noise of the gyro bias, per second [(rad/s)^2/s] (``Q_gyro`` / ``Q_bias``).
    r : float
        Variance of the accelerometer angle [rad^2] (``R``).
    p0 : float
        Both diagonal entries of the initial covariance ``P0 = p0 I`` (report eqs. 27-28).
    init_samples, init_max_rate_std
        Stationary start-up (see :class:`~bb_kalman.estimator.TiltEstimator`).

    Read-outs: :attr:`angle`, :attr:`bias`, :attr:`P` (2x2 tuple), :attr:`gain` (last K).
    """

    def __init__(self, q_angle: float = DEFAULT_Q_ANGLE, q_bias: float = DEFAULT_Q_BIAS,
                 r: float = DEFAULT_R, p0: float = DEFAULT_P0,
                 init_samples: int = DEFAULT_INIT_SAMPLES,
                 init_max_rate_std: float = DEFAULT_INIT_MAX_RATE_STD):
        self.q_angle = _positive('q_angle', q_angle)
        self.q_bias = _positive('q_bias', q_bias)
        self.r = _positive('r', r)
        self.p0 = _positive('p0', p0)
        super().__init__(init_samples, init_max_rate_std)

    def set_tuning(self, q_angle=None, q_bias=None, r=None, p0=None) -> None:
        """Change Q, R (at once) and P0 (used at the next initialisation); all > 0."""
        given = (('q_angle', q_angle), ('q_bias', q_bias), ('r', r), ('p0', p0))
        values = {k: _positive(k, v) for k, v in given if v is not None}
        for k, v in values.items():
            setattr(self, k, v)

    def reset(self) -> None:
        super().reset()
        self.theta = 0.0
        self.b = 0.0
        self.p00 = self.p11 = self.p0
        self.p01 = self.p10 = 0.0
        self.k0 = self.k1 = 0.0

    def initialise(self, theta: float, bias: float, p0: float | None = None) -> None:
        """Start from ``[theta, bias]`` with ``P0 = p0 I`` (default: the configured p0)."""
        p0 = self.p0 if p0 is None else _positive('p0', p0)
        self.theta = float(theta)
        self.b = float(bias)
        self.p00 = self.p11 = p0
        self.p01 = self.p10 = 0.0
        self._initialised = True

    def step(self, rate: float, theta_acc: float, dt: float) -> None:
        """``KF(newAngle, newRate, dt)`` of the report's sketch, in radians."""
        # predict the state, eq. 25: theta += dt * (rate - bias)
        theta = self.theta + dt * (rate - self.b)
        # predict the covariance, eq. 13 expanded: P = A P A' + Q dt
        p11 = self.p11
        p00 = self.p00 + dt * (dt * p11 - self.p01 - self.p10 + self.q_angle)
        p01 = self.p01 - dt * p11
        p10 = self.p10 - dt * p11
        p11 = p11 + self.q_bias * dt
        # gain, eqs. 14, 38-39: S = P00 + R, K = [P00, P10]' / S
        s = p00 + self.r
        k0 = p00 / s
        k1 = p10 / s
        # update, eq. 15: innovation y = z - theta
        y = theta_acc - theta
        self.theta = theta + k0 * y
        self.b += k1 * y
        # eq. 16: P -= K H P  (H P = first row of P)
        self.p00 = p00 - k0 * p00
        self.p01 = p01 - k0 * p01
        self.p10 = p10 - k1 * p00
        self.p11 = p11 - k1 * p01
        self.k0 = k0
        self.k1 = k1

    @property
    def angle(self) -> float:
        return self.theta

    @property
    def bias(self) -> float:
        return self.b

    @property
    def angle_variance(self) -> float:
        return self.p00

    @property
    def bias_variance(self) -> float:
        return self.p11

    @property
    def P(self) -> tuple:
        """Covariance ``((P00, P01), (P10, P11))`` [rad^2, rad^2/s; rad^2/s, (rad/s)^2]."""
        return ((self.p00, self.p01), (self.p10, self.p11))

    @property
    def gain(self) -> tuple:
        """Kalman gain ``(K0, K1)`` of the last step (angle, bias)."""
        return (self.k0, self.k1)


class TiltKalmanMatrix:
    """The same filter in plain matrix form (eqs. 12-16, numpy): the reference implementation.

    Same parameters and units as :class:`TiltKalman`; no start-up logic (call
    :meth:`initialise`).
    """

    H = np.array([[1.0, 0.0]])

    def __init__(self, q_angle: float = DEFAULT_Q_ANGLE, q_bias: float = DEFAULT_Q_BIAS,
                 r: float = DEFAULT_R):
        self.q = np.array([_positive('q_angle', q_angle), _positive('q_bias', q_bias)])
        self.R = np.array([[_positive('r', r)]])
        self.x = np.zeros(2)
        self.P = np.eye(2)
        self.K = np.zeros(2)

    def initialise(self, theta: float, bias: float, p0: float) -> None:
        self.x = np.array([float(theta), float(bias)])
        self.P = _positive('p0', p0) * np.eye(2)

    def step(self, rate: float, theta_acc: float, dt: float) -> None:
        A = np.array([[1.0, -dt], [0.0, 1.0]])
        B = np.array([dt, 0.0])
        Q = np.diag(self.q) * dt
        H = self.H
        x = A @ self.x + B * rate                       # eq. 12: x = A x + B u
        P = A @ self.P @ A.T + Q                        # eq. 13: P = A P A' + Q
        S = H @ P @ H.T + self.R                        # innovation covariance S = H P H' + R
        K = P @ H.T @ np.linalg.inv(S)                  # eq. 14: K = P H' S^-1
        self.x = x + (K @ (np.array([theta_acc]) - H @ x))   # eq. 15
        self.P = P - K @ H @ P                          # eq. 16
        self.K = K[:, 0]

    @property
    def angle(self) -> float:
        return float(self.x[0])

    @property
    def bias(self) -> float:
        return float(self.x[1])


def steady_state_gain(dt: float, q_angle: float = DEFAULT_Q_ANGLE, q_bias: float = DEFAULT_Q_BIAS,
                      r: float = DEFAULT_R, tol: float = 1e-15, max_steps: int = 1_000_000):
    """Steady-state Kalman gain ``(K0, K1)`` and covariance at a fixed sample period ``dt`` [s].

    Iterates the filter's own covariance recursion (the gain does not depend on the data)
    until the gain changes by less than ``tol``.
    """
    kf = TiltKalman(q_angle, q_bias, r, p0=r)
    kf.initialise(0.0, 0.0)
    last = (math.inf, math.inf)
    for _ in range(max_steps):
        kf.step(0.0, 0.0, dt)
        if abs(kf.k0 - last[0]) < tol and abs(kf.k1 - last[1]) < tol:
            return kf.gain, kf.P
        last = kf.gain
    raise RuntimeError(f'Kalman gain did not converge in {max_steps} steps (dt={dt})')

