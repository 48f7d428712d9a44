"""Is a filter tuning safe to run? The one check of the estimator nodes and the batch path (no rclpy).

A tuning can be valid (every number positive and within its range) and still make the estimate
useless or divergent. :func:`tuning_problem` refuses, with the reason:

- a noise variance or time constant that is zero, negative or not finite;
- a Kalman Q/R whose steady-state Riccati equation (at the nominal sample period) has no finite
  positive-definite solution (the covariance recursion then does not settle: the filter
  diverges, or float64 cannot represent it);
- an estimate error that decays more slowly than :data:`MAX_ERROR_TIME_CONSTANT` (the slowest
  mode of the steady-state error dynamics ``(I - K H) A``): such a filter practically never
  converges, and the gyro bias it integrates makes the angle drift away;
- an accelerometer weight per sample of :data:`MAX_ACCEL_WEIGHT` or more (the Kalman filter's
  steady ``K0``; the complementary filter's ``1 - beta``, i.e. a time constant at or below the
  sample period): the "estimate" is then the accelerometer's noise and the robot's own
  acceleration.

The model Kalman filter (:mod:`bb_kalman.model_kalman`) designs its noise from stated sensor
figures; only their signs are checked here.

Units: SI, radians. ``dt`` is the sample period [s] the check assumes (the graph's 200 Hz).
"""

from __future__ import annotations

import math

import numpy as np

NOMINAL_PERIOD = 0.005
"""s: the sample period the tuning is judged at (the sim's and the report's 200 Hz loop)."""

MAX_ERROR_TIME_CONSTANT = 60.0
"""s: the slowest error mode must decay faster than this (the report's tuning: 1.73 s)."""

MAX_ACCEL_WEIGHT = 0.5
"""Largest accelerometer weight per sample (the report's tuning: K0 = 0.056)."""

#: The parameters each kind of filter is judged on (the cores' names).
CHECKED = {'kalman': ('q_angle', 'q_bias', 'r'), 'complementary': ('time_constant',),
           'model': ('accel_noise_density', 'gyro_noise_density', 'bias_walk',
                     'voltage_sigma', 'force_density')}


def _positive_problem(values: dict) -> str | None:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{name} must be a number, got {value!r}'
        if not (math.isfinite(value) and value > 0.0):
            return f'{name} = {value!r}: must be finite and > 0 (a zero or negative noise ' \
                   f'variance or time constant makes the filter diverge)'
    return None


def kalman_steady_state(q_angle: float, q_bias: float, r: float, dt: float = NOMINAL_PERIOD):
    """``(P, K, rho)`` of the 2-state filter of :mod:`bb_kalman.tilt_kalman` at period ``dt``.

    ``P`` (2x2) is the predicted covariance solving the discrete algebraic Riccati equation
    ``P = A P A' - A P H' (H P H' + R)^-1 H P A' + Q``, with ``A = [[1, -dt], [0, 1]]``,
    ``H = [1, 0]``, ``Q = diag(q_angle, q_bias) dt``; ``K = P H' / (H P H' + R)`` the gain
    (angle, bias); ``rho`` the spectral radius of the error dynamics ``(I - K H) A``.
    Raises ``numpy.linalg.LinAlgError`` (or ``ValueError``) when there is no finite solution.
    """
    from scipy.linalg import solve_discrete_are
    a = np.array([[1.0, -dt], [0.0, 1.0]])
    h = np.array([[1.0, 0.0]])
    q = np.diag([q_angle, q_bias]) * dt
    p = solve_discrete_are(a.T, h.T, q, np.array([[r]]))   # the filter's DARE (dual of LQR)
    k = p @ h.T / (h @ p @ h.T + r)                          # K = P H' S^-1
    rho = float(max(abs(np.linalg.eigvals((np.eye(2) - k @ h) @ a))))
    return p, k[:, 0], rho


def kalman_problem(q_angle: float, q_bias: float, r: float,
                   dt: float = NOMINAL_PERIOD) -> str | None:
    """Why the 2-state Kalman tuning (Q per second, R per sample) is unsafe, or None."""
    problem = _positive_problem({'q_angle': q_angle, 'q_bias': q_bias, 'r': r})
    if problem:
        return problem
    what = f'q_angle {q_angle:g}, q_bias {q_bias:g}, r {r:g} at {1.0 / dt:g} Hz'
    try:
        with np.errstate(all='ignore'):
            p, k, rho = kalman_steady_state(q_angle, q_bias, r, dt)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return f'{what}: the steady-state Riccati equation has no finite solution ({exc})'
    eig = np.linalg.eigvalsh(0.5 * (p + p.T))
    if not (np.all(np.isfinite(p)) and eig[0] > 0.0 and eig[0] > 1e-12 * eig[-1]):
        return (f'{what}: the steady-state covariance is not positive definite '
                f'(eigenvalues {eig[0]:.3g}, {eig[-1]:.3g}): the filter does not settle')
    if not rho < 1.0:
        return f'{what}: the estimate error does not decay (spectral radius {rho:.12g})'
    tau = -dt / math.log(rho)
    if tau > MAX_ERROR_TIME_CONSTANT:
        return (f'{what}: the estimate error decays with a time constant of {tau:.3g} s '
                f'(> {MAX_ERROR_TIME_CONSTANT:g} s): the filter practically never converges '
                f'and the gyro bias is not tracked')
    if k[0] >= MAX_ACCEL_WEIGHT:
        return (f'{what}: steady-state accelerometer gain K0 = {k[0]:.3g} (>= '
                f'{MAX_ACCEL_WEIGHT:g}): the estimate is the accelerometer\'s noise and motion')
    return None


def complementary_problem(time_constant: float, dt: float = NOMINAL_PERIOD) -> str | None:
    """Why the complementary filter's time constant tau [s] is unsafe, or None."""
    problem = _positive_problem({'time_constant': time_constant})
    if problem:
        return problem
    weight = dt / (time_constant + dt)                      # 1 - beta, beta = tau/(tau + dt)
    if weight >= MAX_ACCEL_WEIGHT:
        return (f'time_constant {time_constant:g} s is not above the sample period '
                f'{dt:g} s: accelerometer weight 1 - beta = {weight:.3g} (>= '
                f'{MAX_ACCEL_WEIGHT:g}), the estimate is the accelerometer\'s noise and motion')
    if time_constant > MAX_ERROR_TIME_CONSTANT:
        return (f'time_constant {time_constant:g} s (> {MAX_ERROR_TIME_CONSTANT:g} s): an '
                f'estimate error practically never decays, the gyro bias left after the '
                f'start-up makes the angle drift away')
    return None


def tuning_problem(kind: str, values: dict, dt: float = NOMINAL_PERIOD) -> str | None:
    """Why the tuning ``values`` (the cores' parameter names, e.g. ``q_angle``, ``r``,
    ``time_constant``; other keys ignored) of a filter of ``kind`` ('kalman',
    'complementary', 'model') is unsafe, or None. See the module docstring."""
    if kind not in CHECKED:
        raise ValueError(f'unknown filter kind {kind!r}: one of {sorted(CHECKED)}')
    given = {k: values[k] for k in CHECKED[kind] if k in values}
    if kind == 'kalman':
        from bb_kalman.tilt_kalman import DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R
        return kalman_problem(given.get('q_angle', DEFAULT_Q_ANGLE),
                              given.get('q_bias', DEFAULT_Q_BIAS), given.get('r', DEFAULT_R), dt)
    if kind == 'complementary':
        from bb_kalman.complementary import DEFAULT_TIME_CONSTANT
        return complementary_problem(given.get('time_constant', DEFAULT_TIME_CONSTANT), dt)
    return _positive_problem(given)
