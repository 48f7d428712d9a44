"""Linear-quadratic regulator gains (continuous and discrete time) from the plant model.

Pure numpy/scipy. Sign convention: ``u = -K x`` with ``u`` the motor voltage [V] and
``x = [x, x_dot, theta, theta_dot]`` in SI units; the duty cycle sent to the motors is
``u / supply_voltage`` clamped to [-1, 1] (:func:`voltage_to_duty`).

Defaults are the report's (eq. 57-58): ``Q = C'C`` with ``C = I`` (so ``Q = I``) and ``R = 1``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg

from bb_description.linear_model import LinearModel

DEFAULT_Q_DIAG = (1.0, 1.0, 1.0, 1.0)
DEFAULT_R = 1.0


@dataclasses.dataclass(frozen=True)
class LqrDesign:
    """An LQR design: gain ``K`` (1x4, V per SI state unit), Riccati solution ``S``, poles.

    ``closed_loop_poles`` are eigenvalues of ``A - B K`` (continuous, 1/s) or of
    ``Ad - Bd K`` (discrete, z-plane) according to ``period`` (``None`` = continuous).
    """

    K: np.ndarray
    S: np.ndarray
    closed_loop_poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    period: float | None = None


def _check_square_psd(name: str, M: np.ndarray, n: int, definite: bool) -> np.ndarray:
    if M.shape != (n, n):
        raise ValueError(f'{name} must be {n}x{n}, got shape {M.shape}')
    if not np.all(np.isfinite(M)):
        raise ValueError(f'{name} must be finite, got {M.tolist()}')
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12):
        raise ValueError(f'{name} must be symmetric, got {M.tolist()}')
    eig = np.linalg.eigvalsh((M + M.T) / 2)
    if definite and not np.all(eig > 0):
        raise ValueError(f'{name} must be positive definite, eigenvalues {eig.tolist()}')
    if not definite and not np.all(eig >= -1e-12 * max(1.0, float(np.max(np.abs(eig))))):
        raise ValueError(f'{name} must be positive semidefinite, eigenvalues {eig.tolist()}')
    return (M + M.T) / 2


def weights(q=None, r=None, n: int = 4, m: int = 1):
    """Normalise ``Q`` and ``R``: a diagonal (sequence of n) or a full matrix; a scalar ``R``.

    Raises ``ValueError`` for a wrong shape, a non-finite entry, an asymmetric matrix, a
    ``Q`` that is not positive semidefinite or an ``R`` that is not positive definite.
    """
    q = DEFAULT_Q_DIAG if q is None else q
    r = DEFAULT_R if r is None else r
    Q = np.asarray(q, dtype=float)
    if Q.ndim == 1:
        if Q.shape != (n,):
            raise ValueError(f'Q diagonal must have {n} entries, got {Q.shape[0]}')
        Q = np.diag(Q)
    R = np.asarray(r, dtype=float)
    if R.ndim == 0:
        R = R.reshape(1, 1)
    elif R.ndim == 1:
        R = np.diag(R)
    return (_check_square_psd('Q', Q, n, definite=False),
            _check_square_psd('R', R, m, definite=True))


def _check_ab(A, B):
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f'A must be square, got shape {A.shape}')
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.shape[0] != A.shape[0]:
        raise ValueError(f'B must have {A.shape[0]} rows, got shape {B.shape}')
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError('A and B must be finite')
    return A, B


def lqr(A, B, Q=None, R=None) -> LqrDesign:
    """Continuous-time LQR: minimise the integral of ``x'Qx + u'Ru`` for ``x_dot = Ax + Bu``.

    ``S`` solves ``A'S + SA - SBR^-1B'S + Q = 0``; ``K = R^-1 B' S``.
    Raises ``ValueError`` (with scipy's reason) when no stabilising solution exists.
    """
    A, B = _check_ab(A, B)
    Q, R = weights(Q, R, A.shape[0], B.shape[1])
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f'continuous Riccati equation has no stabilising solution: {exc}') from exc
    K = np.linalg.solve(R, B.T @ S)                                   # K = R^-1 B' S
    return LqrDesign(K=K, S=S, closed_loop_poles=np.linalg.eigvals(A - B @ K), Q=Q, R=R)


def dlqr(Ad, Bd, Q=None, R=None, period: float | None = None) -> LqrDesign:
    """Discrete-time LQR: minimise the sum of ``x'Qx + u'Ru`` for ``x[k+1] = Ad x[k] + Bd u[k]``.

    ``S = Ad'S Ad - Ad'S Bd (R + Bd'S Bd)^-1 Bd'S Ad + Q``; ``K = (R + Bd'S Bd)^-1 Bd'S Ad``.
    """
    Ad, Bd = _check_ab(Ad, Bd)
    Q, R = weights(Q, R, Ad.shape[0], Bd.shape[1])
    try:
        S = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f'discrete Riccati equation has no stabilising solution: {exc}') from exc
    K = np.linalg.solve(R + Bd.T @ S @ Bd, Bd.T @ S @ Ad)
    return LqrDesign(K=K, S=S, closed_loop_poles=np.linalg.eigvals(Ad - Bd @ K), Q=Q, R=R,
                     period=period)


def design_continuous(model: LinearModel, q_diag=None, r=None) -> LqrDesign:
    """Continuous LQR of a :class:`LinearModel` (Q diagonal ``q_diag``, scalar ``r``)."""
    return lqr(model.A, model.B, q_diag, r)


def design_discrete(model: LinearModel, period: float, q_diag=None, r=None) -> LqrDesign:
    """Discrete LQR of ``model`` discretised by zero-order hold at ``period`` [s].

    The weights are used as given per sample (the report's ``Q = I, R = 1`` read per period).
    """
    period = float(period)
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f'control period must be finite and > 0 s, got {period!r}')
    ad, bd = model.discretize(period)
    return dlqr(ad, bd, q_diag, r, period=period)


def voltage_to_duty(voltage: float, supply_voltage: float) -> float:
    """Duty cycle ``voltage / supply_voltage`` clamped to [-1, 1] (NaN -> 0)."""
    if not math.isfinite(voltage):
        return 0.0
    return float(min(1.0, max(-1.0, voltage / supply_voltage)))


class LqrController:
    """State feedback ``u = -K x`` [V] (no internal state), with the duty conversion.

    Parameters
    ----------
    K : array_like, shape (4,) or (1, 4)
        Gain in V per (m, m/s, rad, rad/s).
    supply_voltage : float
        Battery voltage [V]: duty = u / supply_voltage.
    """

    def __init__(self, K, supply_voltage: float):
        K = np.asarray(K, dtype=float).reshape(-1)
        if K.shape != (4,) or not np.all(np.isfinite(K)):
            raise ValueError(f'K must be 4 finite numbers, got {K.tolist()}')
        if not (math.isfinite(supply_voltage) and supply_voltage > 0):
            raise ValueError(f'supply_voltage must be > 0 V, got {supply_voltage!r}')
        self.K = K
        self.supply_voltage = float(supply_voltage)

    @property
    def K(self) -> np.ndarray:
        """The gain, shape (4,) [V per m, m/s, rad, rad/s]."""
        return self._K

    @K.setter
    def K(self, K) -> None:
        self._K = K
        self._neg_K = -K          # -K, formed once: voltage() is called every sample

    def voltage(self, state) -> float:
        """Unsaturated voltage ``-K x`` [V]."""
        x = np.asarray(state, dtype=float)
        if x.shape != (4,):
            x = x.reshape(4)
        return float(self._neg_K.dot(x))     # ndarray.dot: np.dot's BLAS call, no dispatch

    def duty(self, state) -> float:
        """Duty in [-1, 1] for ``state`` = ``[x, x_dot, theta, theta_dot]``."""
        return voltage_to_duty(self.voltage(state), self.supply_voltage)
