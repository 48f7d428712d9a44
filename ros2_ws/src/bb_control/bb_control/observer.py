"""State observer: the travel speed from the model, the applied voltage and the encoder angle.

Pure numpy/scipy. Why: the encoders give the wheel angle in ticks of 11 mrad and a speed
differenced over 10 samples (50 ms): fed straight into the LQR's large speed gain (about
-44 V/(m/s), mostly the back-EMF compensation) that delayed or quantised speed makes the loop
chatter between the saturation limits (docs/control.md). The motors' response to a voltage is
well known (the model), so a steady-state Kalman filter on the linear model predicts the speed
from the voltage actually applied and corrects it with the measured travel, tilt and tilt rate.

Discrete model at the sample period ``T`` (zero-order hold): ``xi[k+1] = Ad xi[k] + Bd u[k]``,
measurements ``y = [x, theta, theta_dot]`` with ``x = r (phi + theta)`` from the encoder angle.
Process noise: a voltage disturbance of standard deviation ``sigma_u`` [V] (model and motor
errors) plus a small white acceleration; measurement noise: the encoder quantisation and the
estimator's noise.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from bb_control.model import LinearModel

C_MEAS = np.array([[1.0, 0.0, 0.0, 0.0],
                   [0.0, 0.0, 1.0, 0.0],
                   [0.0, 0.0, 0.0, 1.0]])


class StateObserver:
    """Steady-state Kalman filter for ``[x, x_dot, theta, theta_dot]``.

    Parameters
    ----------
    model : LinearModel
    period : float
        Sample period [s] the gain is designed for.
    sigma_u : float
        Std of the input disturbance [V].
    sigma_x, sigma_theta, sigma_rate : float
        Measurement noise std of the travel [m], tilt [rad] and tilt rate [rad/s].
    """

    def __init__(self, model: LinearModel, period: float, sigma_u: float = 0.5,
                 sigma_x: float = 2e-4, sigma_theta: float = 2e-3, sigma_rate: float = 2e-2,
                 sigma_acc: float = 0.05):
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f'observer period must be > 0 s, got {period!r}')
        for name, v in (('sigma_u', sigma_u), ('sigma_x', sigma_x), ('sigma_theta', sigma_theta),
                        ('sigma_rate', sigma_rate), ('sigma_acc', sigma_acc)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'observer {name} must be > 0, got {v!r}')
        self.model = model
        self.period = float(period)
        self.Ad, self.Bd = model.discretize(period)
        G = np.zeros((4, 2))
        G[1, 0] = G[3, 1] = period            # white accelerations on x_dd and theta_dd
        Qn = (self.Bd @ self.Bd.T) * sigma_u ** 2 + G @ G.T * sigma_acc ** 2
        Rn = np.diag([sigma_x ** 2, sigma_theta ** 2, sigma_rate ** 2])
        # prior covariance P: P = Ad P Ad' - Ad P C'(C P C' + Rn)^-1 C P Ad' + Qn
        P = scipy.linalg.solve_discrete_are(self.Ad.T, C_MEAS.T, Qn, Rn)
        self.L = P @ C_MEAS.T @ np.linalg.inv(C_MEAS @ P @ C_MEAS.T + Rn)
        self.xhat = np.zeros(4)
        self.initialized = False

    def reset(self, state=None) -> None:
        """Start again (at ``state`` if given, else at the next measurement, speeds zero)."""
        if state is None:
            self.initialized = False
            self.xhat = np.zeros(4)
        else:
            self.xhat = np.asarray(state, dtype=float).reshape(4).copy()
            self.initialized = True

    def update(self, u_applied: float, y, steps: int = 1, x_dot_init: float = 0.0) -> np.ndarray:
        """Predict ``steps`` periods with the voltage applied since the last call, correct with
        ``y = [x, theta, theta_dot]`` (m, rad, rad/s). The first call after a reset starts from
        ``y`` with the speed ``x_dot_init`` [m/s]. Returns the estimate (a copy).
        """
        y = np.asarray(y, dtype=float).reshape(3)
        if not self.initialized:
            self.xhat = np.array([y[0], float(x_dot_init), y[1], y[2]])
            self.initialized = True
            return self.xhat.copy()
        prior = self.xhat
        for _ in range(max(1, int(steps))):
            prior = self.Ad @ prior + self.Bd[:, 0] * float(u_applied)     # x- = Ad x + Bd u
        self.xhat = prior + self.L @ (y - C_MEAS @ prior)                    # x = x- + L (y - C x-)
        return self.xhat.copy()
