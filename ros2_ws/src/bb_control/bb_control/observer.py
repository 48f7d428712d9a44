"""State observer: the robot's state from the encoder angle, the applied voltage and the model,
with the tilt estimator's output used only for what it gets right.

Pure numpy/scipy. Why (measured on the batch path, docs/control.md):

- the encoders give the wheel angle in ticks of 11 mrad and a speed differenced over 10 samples
  (50 ms): fed straight into the LQR's large speed gain (about -44 V/(m/s), mostly the
  back-EMF compensation) that delayed, quantised speed makes the duty chatter between the
  limits;
- the tilt estimator (the report's Kalman filter, accelerometer at the height of the centre of
  mass) is wrong by several degrees for seconds after the release: the accelerometer sees the
  robot's acceleration, the filter moves its gyro-bias estimate, and both its tilt and its
  bias-corrected rate then carry a slowly decaying offset (0.1-0.3 rad/s on the rate, 3 deg
  on the tilt). An observer that trusts that tilt and rate (the first design here) let the
  robot lean on the offset and run away.

So the observer estimates, besides ``[x, x_dot, theta, theta_dot]``, the two offsets of the
estimator's output: ``e_th`` (tilt) and ``e_r`` (rate), with ``e_th' = e_r`` (the estimator's
tilt integrates its own rate) and both random walks. Measurements::

    y1 = r phi               = x - r theta            (encoder angle: exact up to a tick)
    y2 = theta_estimate      = theta + e_th
    y3 = rate_estimate       = theta_dot + e_r

The absolute tilt is then fixed by the model (gravity: a robot that leans must accelerate to
stay up, which the encoders see and the voltage explains), the estimator's output supplies
the fast, relative part. Discrete model at the sample period ``T`` (zero-order hold):
``xi[k+1] = Ad xi[k] + Bd u[k]``; process noise: a voltage disturbance ``sigma_u`` [V], white
accelerations ``sigma_acc`` on ``x_dd`` and ``theta_dd``, offset random walks ``sigma_rate_drift``
[(rad/s)/sqrt(s)] and ``sigma_tilt_drift`` [rad/sqrt(s)]. Steady-state Kalman gain.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from bb_description.linear_model import LinearModel

N_STATES = 6   # x, x_dot, theta, theta_dot, e_th (tilt offset), e_r (rate offset)


def measurement_matrix(wheel_radius: float) -> np.ndarray:
    """``C`` of ``y = [r phi, theta_estimate, rate_estimate] = C [x, x_dot, theta, theta_dot,
    e_th, e_r]``."""
    r = float(wheel_radius)
    return np.array([[1.0, 0.0, -r, 0.0, 0.0, 0.0],
                     [0.0, 0.0, 1.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0, 0.0, 1.0]])


class StateObserver:
    """Steady-state Kalman filter for ``[x, x_dot, theta, theta_dot]`` plus the estimator's
    offsets (see the module docstring).

    Parameters
    ----------
    model : LinearModel
    period : float
        Sample period [s] the gain is designed for.
    wheel_radius : float
        r [m] (``y1 = r phi``).
    sigma_u : float
        Std of the input disturbance [V].
    sigma_acc : float
        Std of the white accelerations [m/s^2, rad/s^2] (times the period per sample).
    sigma_phi, sigma_theta, sigma_rate : float
        Measurement noise std of ``r phi`` [m], the estimated tilt [rad] and rate [rad/s].
    sigma_rate_drift, sigma_tilt_drift : float
        Random-walk intensities of the rate offset [(rad/s)/sqrt(s)] and tilt offset
        [rad/sqrt(s)].
    """

    def __init__(self, model: LinearModel, period: float, wheel_radius: float,
                 sigma_u: float = 0.5, sigma_acc: float = 0.05, sigma_phi: float = 4.5e-4,
                 sigma_theta: float = 0.01, sigma_rate: float = 0.02,
                 sigma_rate_drift: float = 0.3, sigma_tilt_drift: float = 0.03):
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f'observer period must be > 0 s, got {period!r}')
        if not (math.isfinite(wheel_radius) and wheel_radius > 0):
            raise ValueError(f'observer wheel_radius must be > 0 m, got {wheel_radius!r}')
        for name, v in (('sigma_u', sigma_u), ('sigma_acc', sigma_acc),
                        ('sigma_phi', sigma_phi), ('sigma_theta', sigma_theta),
                        ('sigma_rate', sigma_rate), ('sigma_rate_drift', sigma_rate_drift),
                        ('sigma_tilt_drift', sigma_tilt_drift)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'observer {name} must be > 0, got {v!r}')
        self.model = model
        self.period = float(period)
        self.wheel_radius = float(wheel_radius)
        ad, bd = model.discretize(period)
        self.Ad = np.eye(N_STATES)
        self.Ad[:4, :4] = ad
        self.Ad[4, 5] = period                    # e_th' = e_r
        self.Bd = np.zeros((N_STATES, 1))
        self.Bd[:4] = bd
        self._bd = self.Bd[:, 0]                  # Bd as a vector (a view)
        self.C = measurement_matrix(wheel_radius)
        G = np.zeros((N_STATES, 4))
        G[1, 0] = G[3, 1] = period                # white accelerations on x_dd and theta_dd
        G[5, 2] = G[4, 3] = math.sqrt(period)     # random walks of the offsets
        Qn = (self.Bd @ self.Bd.T) * sigma_u ** 2 + G @ np.diag(
            [sigma_acc ** 2, sigma_acc ** 2, sigma_rate_drift ** 2, sigma_tilt_drift ** 2]) @ G.T
        Rn = np.diag([sigma_phi ** 2, sigma_theta ** 2, sigma_rate ** 2])
        # prior covariance P: P = Ad P Ad' - Ad P C'(C P C' + Rn)^-1 C P Ad' + Qn
        P = scipy.linalg.solve_discrete_are(self.Ad.T, self.C.T, Qn, Rn)
        self.L = P @ self.C.T @ np.linalg.inv(self.C @ P @ self.C.T + Rn)
        self.xhat = np.zeros(N_STATES)
        self.initialized = False

    def reset(self, state=None) -> None:
        """Start again (at ``state`` = ``[x, x_dot, theta, theta_dot]`` if given, offsets 0;
        else at the next measurement)."""
        self.xhat = np.zeros(N_STATES)
        if state is None:
            self.initialized = False
        else:
            self.xhat[:4] = np.asarray(state, dtype=float).reshape(4)
            self.initialized = True

    @property
    def offsets(self) -> tuple[float, float]:
        """The estimated offsets of the tilt estimator's output: (tilt [rad], rate [rad/s])."""
        return float(self.xhat[4]), float(self.xhat[5])

    def update(self, u_applied: float, y, steps: int = 1, x_dot_init: float = 0.0) -> np.ndarray:
        """Predict ``steps`` periods with the voltage applied since the last call, correct with
        ``y = [x, theta, theta_dot]`` (m, rad, rad/s; ``x = r (phi + theta)`` as the controller
        forms it, so ``r phi = x - r theta``). The first call after a reset starts from ``y``
        with the speed ``x_dot_init`` [m/s] and zero offsets. Returns the estimate of
        ``[x, x_dot, theta, theta_dot]`` (a copy).
        """
        x, theta, rate = (float(v) for v in np.asarray(y, dtype=float).reshape(3))
        return np.array(self.estimate(u_applied, x, theta, rate, steps, x_dot_init))

    def estimate(self, u_applied: float, x: float, theta: float, rate: float, steps: int = 1,
                 x_dot_init: float = 0.0) -> list:
        """:meth:`update` with ``y`` as three numbers and the estimate as a list of 4 floats
        (the controller's per-sample call)."""
        x, theta, rate = float(x), float(theta), float(rate)
        if not self.initialized:
            self.xhat = np.array([x, float(x_dot_init), theta, rate, 0.0, 0.0])
            self.initialized = True
            return self.xhat[:4].tolist()
        meas = np.array([x - self.wheel_radius * theta, theta, rate])
        bu = self._bd * float(u_applied)
        # ndarray.dot: the products of @ and np.dot (the same BLAS call), without the
        # dispatch of the np.dot function
        ad = self.Ad
        prior = ad.dot(self.xhat) + bu                                     # x- = Ad x + Bd u
        for _ in range(1, int(steps)):                                     # at least one period
            prior = ad.dot(prior) + bu
        self.xhat = prior + self.L.dot(meas - self.C.dot(prior))           # x = x- + L (y - C x-)
        return self.xhat.tolist()[:4]
