"""The complementary filter of the report's section 3.5 (equations 32-33), in radians (no rclpy).

    theta_k = beta * (theta_{k-1} + (u_k - b) dt) + (1 - beta) * theta_acc_k      (eq. 32)
    tau = beta dt / (1 - beta)   <=>   beta = tau / (tau + dt)                      (eq. 33)

``u`` is the gyro rate about +y [rad/s], ``b`` the bias measured at start-up (the mean of the
stationary samples, as for the Kalman filter; it is not adapted afterwards), ``theta_acc`` the
accelerometer pitch. ``beta`` follows the measured ``dt`` of every step, so the filter keeps its
time constant ``tau`` when the sample rate changes.

Seen from the accelerometer the filter is a first-order low-pass with time constant ``tau``
(its step response after k steps is exactly ``1 - beta^k``); seen from the gyro it is the
complementary high-pass, so a gyro and an accelerometer that agree pass through unchanged.

Default time constant (the tuning rule of docs/estimation.md): the complementary filter gets the
same bandwidth as the report-tuned Kalman filter at the report's 200 Hz, i.e. its accelerometer weight
``1 - beta`` equals the Kalman filter's steady-state angle gain ``K0 = 0.05595``:
``tau = dt (1 - K0) / K0 = 0.0844 s``.
"""

from __future__ import annotations


from bb_kalman.estimator import (
    DEFAULT_INIT_MAX_RATE_STD, DEFAULT_INIT_SAMPLES, StationaryStats, TiltEstimator, _positive)
from bb_kalman.tilt_kalman import DEFAULT_R

DEFAULT_TIME_CONSTANT = 0.0844
"""s: tau for which 1 - beta equals the report's Kalman filter's steady-state K0 at 200 Hz."""


def beta_from_tau(tau: float, dt: float) -> float:
    """Gyro weight ``beta = tau / (tau + dt)`` (eq. 33 solved for beta); tau, dt in s, > 0."""
    return tau / (tau + dt)


def tau_from_beta(beta: float, dt: float) -> float:
    """Time constant ``tau = beta dt / (1 - beta)`` [s] (eq. 33); 0 < beta < 1."""
    if not 0.0 < beta < 1.0:
        raise ValueError(f'beta must be in (0, 1), got {beta!r}')
    return beta * dt / (1.0 - beta)


def tau_for_gain(k0: float, dt: float) -> float:
    """The tau whose accelerometer weight ``1 - beta`` is ``k0`` at period ``dt``."""
    if not 0.0 < k0 < 1.0:
        raise ValueError(f'k0 must be in (0, 1), got {k0!r}')
    return dt * (1.0 - k0) / k0


class ComplementaryTilt(TiltEstimator):
    """Complementary tilt filter with the report's stationary start-up.

    Parameters
    ----------
    time_constant : float
        ``tau`` [s], > 0.
    init_samples, init_max_rate_std
        Stationary start-up (the bias is the mean gyro rate; see
        :class:`~bb_kalman.estimator.TiltEstimator`).

    :attr:`angle_variance` is a steady-state approximation (the filter has no covariance of its
    own): ``[(1-beta)^2 s_a^2 + beta^2 dt^2 s_g^2] / (1 - beta^2) + tau^2 s_g^2 / N``, with the
    accelerometer-angle and gyro variances ``s_a^2``, ``s_g^2`` measured over the N start-up
    samples (report eq. 29): white accelerometer and gyro noise through the filter, plus the
    offset ``tau * (bias error)`` left by a bias averaged over N noisy samples.
    """

    def __init__(self, time_constant: float = DEFAULT_TIME_CONSTANT,
                 init_samples: int = DEFAULT_INIT_SAMPLES,
                 init_max_rate_std: float = DEFAULT_INIT_MAX_RATE_STD):
        self.time_constant = time_constant
        self._var_acc = DEFAULT_R
        self._var_rate = 0.0
        self._n_bias = 1
        super().__init__(init_samples, init_max_rate_std)

    @property
    def time_constant(self) -> float:
        return self._tau

    @time_constant.setter
    def time_constant(self, tau: float) -> None:
        self._tau = _positive('time_constant', tau)

    def reset(self) -> None:
        super().reset()
        self.theta = 0.0
        self.b = 0.0
        self._dt = 0.0
        self.beta = 1.0

    def start(self, stats: StationaryStats) -> None:
        self._var_acc = stats.theta_acc_var
        self._var_rate = stats.rate_var
        self._n_bias = stats.n
        super().start(stats)

    def initialise(self, theta: float, bias: float) -> None:
        self.theta = float(theta)
        self.b = float(bias)
        self._initialised = True

    def step(self, rate: float, theta_acc: float, dt: float) -> None:
        beta = self._tau / (self._tau + dt)                           # eq. 33
        # eq. 32: gyro-integrated angle (high-passed) + accelerometer angle (low-passed)
        self.theta = beta * (self.theta + (rate - self.b) * dt) + (1.0 - beta) * theta_acc
        self.beta = beta
        self._dt = dt

    @property
    def angle(self) -> float:
        return self.theta

    @property
    def bias(self) -> float:
        return self.b

    @property
    def bias_variance(self) -> float:
        """Variance of the start-up mean of the gyro rate, s_g^2 / N [(rad/s)^2]."""
        return self._var_rate / self._n_bias

    @property
    def angle_variance(self) -> float:
        beta, dt = self.beta, self._dt
        if beta >= 1.0:                       # no step yet: the start-up angle's variance
            return self._var_acc / self._n_bias
        noise = ((1.0 - beta) ** 2 * self._var_acc + (beta * dt) ** 2 * self._var_rate) \
            / (1.0 - beta * beta)
        return noise + self._tau * self._tau * self.bias_variance
