"""The plant model of the two-wheeled robot: the one source of the model used for design.

Pure numpy/scipy (no rclpy). Derived in ``docs/model.md`` from the Lagrangian of a rigid body
(mass ``M_b``, inertia ``J_b`` about its centre of mass at height ``L`` above the axle) on two
wheels (each mass ``M_w``, inertia ``J_w`` about the axle, radius ``r``) that roll without slip,
driven by two DC gearmotors that get the same voltage ``V``.

Conventions (REP-103 and the project contract):

- state ``[x, x_dot, theta, theta_dot]``: ``x`` [m] the axle's travel along +x (forward),
  ``theta`` [rad] the body's pitch about +y, positive when the top leans forward;
- input ``V`` [V], applied to both motors; ``V > 0`` drives the wheels forward;
- the wheel angle ``phi`` measured by the encoders is relative to the body, so the wheel's
  absolute angle is ``phi + theta`` and ``x = r (phi + theta)``;
- each motor's torque on its wheel is ``tau_1 = K_m (V - K_e w) / R - b w`` with
  ``w = phi_dot = x_dot / r - theta_dot`` (the wheel speed relative to the body); the reaction
  ``-tau_1`` acts on the body.

Equations of motion (total motor torque ``tau = 2 tau_1``)::

    (M_b + 2 M_w + 2 J_w / r^2) x_dd + M_b L cos(theta) theta_dd - M_b L sin(theta) theta_d^2 = tau / r
    M_b L cos(theta) x_dd + (J_b + M_b L^2) theta_dd - M_b g L sin(theta)               = -tau

The module also implements the report's equations 49-53 (:func:`report_equations_model`) and
its Appendix 1 MATLAB script (:func:`report_matlab_model`) literally, so that the differences can
be shown by numbers (``docs/model.md``, ``bb_description/test/test_linear_model.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.signal

STATE_NAMES = ('x', 'x_dot', 'theta', 'theta_dot')
STATE_UNITS = ('m', 'm/s', 'rad', 'rad/s')


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """Continuous-time linear state-space model ``xi_dot = A xi + B u``, ``y = C xi + D u``.

    Attributes
    ----------
    A : ndarray, shape (4, 4)
        State matrix, state ``[x, x_dot, theta, theta_dot]`` in SI units.
    B : ndarray, shape (4, 1)
        Input matrix, input = voltage on both motors [V].
    C : ndarray, shape (4, 4)
        Output matrix (identity: every state is measured, as in the report's eq. 57).
    D : ndarray, shape (4, 1)
        Feed-through (zero).
    name : str
        Where the model comes from (``'derived'``, ``'report eq. 49-53'``, ``'report MATLAB'``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    name: str = 'derived'
    motor_time_constant_s: float = float('nan')

    def poles(self) -> np.ndarray:
        """Open-loop poles (eigenvalues of A), sorted by real part, 1/s."""
        p = np.linalg.eigvals(self.A)
        return p[np.argsort(p.real)]

    def open_loop_poles(self) -> np.ndarray:
        """Alias of :meth:`poles`."""
        return self.poles()

    def unstable_pole(self) -> float:
        """The largest real part of the open-loop poles, 1/s (> 0: the robot falls)."""
        return float(np.max(self.poles().real))

    def motor_time_constant(self) -> float:
        """Time constant of one wheel spun by its motor with the body held, s.

        ``J_w w_dot = -(K_m K_e / R + b) w + K_m V / R``  ->  ``T = J_w R / (K_m K_e + b R)``.
        """
        return self.motor_time_constant_s

    def transfer_function(self, output: int):
        """Numerator and denominator polynomials (highest power first) of output/V.

        ``output`` is the state index (0: x, 2: theta). Leading numerator coefficients that are
        numerically zero are dropped.
        """
        c = np.zeros((1, 4))
        c[0, output] = 1.0
        num, den = scipy.signal.ss2tf(self.A, self.B, c, np.zeros((1, 1)))
        num = np.atleast_1d(np.squeeze(num))
        scale = max(np.max(np.abs(num)), 1e-300)
        first = 0
        while first < len(num) - 1 and abs(num[first]) < 1e-9 * scale:
            first += 1
        return num[first:], den

    def zeros(self, output: int) -> np.ndarray:
        """Finite zeros of output/V (``output`` = state index, 0: x, 2: theta), 1/s."""
        num, _ = self.transfer_function(output)
        if len(num) <= 1:
            return np.zeros(0)
        z = np.roots(num)
        return z[np.argsort(z.real)]

    def discretize(self, period: float):
        """Zero-order-hold discretisation at ``period`` [s]: ``(Ad, Bd)``."""
        period = float(period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be a finite number > 0 s, got {period!r}')
        ad, bd, _, _, _ = scipy.signal.cont2discrete(
            (self.A, self.B, self.C, self.D), period, method='zoh')
        return ad, bd


def _masses(robot):
    """The entries of the mass matrix of the linearised system and the motor coefficients."""
    mb, mw, jb, jw = robot.body_mass, robot.wheel_mass, robot.body_inertia, robot.wheel_inertia
    r, L, g = robot.wheel_radius, robot.com_height, robot.gravity
    m11 = mb + 2.0 * mw + 2.0 * jw / r ** 2      # translational inertia of the whole robot
    m12 = mb * L                                  # coupling body <-> travel
    m22 = jb + mb * L ** 2                        # body about the axle
    return m11, m12, m22, mb * g * L


def _motor_coefficients(robot):
    """Total torque of both motors ``tau = kv V - kw w`` (w relative wheel speed): (kv, kw)."""
    km, ke, res, b = robot.motor_km, robot.motor_ke, robot.motor_resistance, robot.motor_friction
    kv = 2.0 * km / res                 # N m / V
    kw = 2.0 * (km * ke / res + b)      # N m s / rad (back-EMF plus viscous friction)
    return kv, kw


def motor_time_constant(robot) -> float:
    """One wheel driven by its motor with the body held: ``J_w R / (K_m K_e + b R)`` [s]."""
    return robot.wheel_inertia * robot.motor_resistance / (
        robot.motor_km * robot.motor_ke + robot.motor_friction * robot.motor_resistance)


def linearized_model(robot) -> LinearModel:
    """The model linearised about upright rest, derived from first principles.

    Parameters
    ----------
    robot : bb_description.robot_params.RobotParams
        The physical parameters (SI units).

    Returns
    -------
    LinearModel
        ``A`` (4x4), ``B`` (4x1), ``C = I`` (4x4), ``D = 0`` (4x1).
    """
    m11, m12, m22, mgl = _masses(robot)
    kv, kw = _motor_coefficients(robot)
    r = robot.wheel_radius
    M = np.array([[m11, m12], [m12, m22]])            # mass matrix at theta = 0
    # Generalised forces (virtual work tau * d(phi) with phi = x/r - theta):
    #   [Q_x, Q_theta] = [1/r, -1] * tau,  tau = kv V - kw (x_dot/r - theta_dot)
    g_tau = np.array([1.0 / r, -1.0])
    # Linearised: M [x_dd, th_dd] = [0, mgl theta] + g_tau (kv V - kw (x_dot / r - th_dot))
    f_state = np.zeros((2, 4))                       # rows: x_dd, th_dd before M^-1
    f_state[1, 2] = mgl                              # gravity
    f_state[:, 1] += g_tau * (-kw / r)               # damping of x_dot
    f_state[:, 3] += g_tau * kw                      # damping of theta_dot
    f_input = (g_tau * kv).reshape(2, 1)
    minv = np.linalg.inv(M)
    acc_state = minv @ f_state
    acc_input = minv @ f_input
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    A[1, :] = acc_state[0]
    A[3, :] = acc_state[1]
    B = np.zeros((4, 1))
    B[1, 0] = acc_input[0, 0]
    B[3, 0] = acc_input[1, 0]
    return LinearModel(A=A, B=B, C=np.eye(4), D=np.zeros((4, 1)), name='derived',
                       motor_time_constant_s=motor_time_constant(robot))


def closed_form_coefficients(robot) -> dict:
    """The entries of A and B of :func:`linearized_model` written out as closed forms.

    Same structure as the report's eq. 45/46 (``A[1] = [0, a, beta, -r a]``,
    ``A[3] = [0, c, delta, -r c]``, ``B = [0, a eps, 0, c eps]``) with the report's names:
    ``alpha, beta, gamma, delta, epsilon``. Used by the tests as a second, hand-expanded
    formulation of the same physics.
    """
    mb, mw, jb, jw = robot.body_mass, robot.wheel_mass, robot.body_inertia, robot.wheel_inertia
    r, L, g = robot.wheel_radius, robot.com_height, robot.gravity
    km, ke, res, b = robot.motor_km, robot.motor_ke, robot.motor_resistance, robot.motor_friction
    den = 2 * (jb * jw + jw * L ** 2 * mb + jb * mw * r ** 2 + L ** 2 * mb * mw * r ** 2) \
        + jb * mb * r ** 2                            # = r^2 det(M)
    damping = -(res * b + ke * km)                    # the report writes (R b - K_e K_m)
    alpha = 2 * damping * (mb * L ** 2 + mb * r * L + jb) / (res * den)
    beta = -L ** 2 * mb ** 2 * g * r ** 2 / den
    gamma = -2 * damping * (2 * jw + mb * r ** 2 + 2 * mw * r ** 2 + L * mb * r) / (res * r * den)
    delta = L * mb * g * (2 * jw + mb * r ** 2 + 2 * mw * r ** 2) / den
    epsilon = km * r / damping
    return dict(alpha=alpha, beta=beta, gamma=gamma, delta=delta, epsilon=epsilon, den=den)


def _structured(alpha, beta, gamma, delta, b2, b4, r, a44, name):
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, alpha, beta, -r * alpha],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, gamma, delta, a44]])
    B = np.array([[0.0], [b2], [0.0], [b4]])
    return LinearModel(A=A, B=B, C=np.eye(4), D=np.zeros((4, 1)), name=name)


def report_equations_model(robot) -> LinearModel:
    """The report's eq. 45-53, implemented literally (including eq. 52's repeated term).

    ``A = [[0,1,0,0],[0,a,b,-r a],[0,0,0,1],[0,g,d,-r g]]``, ``B = [0, a e, 0, g e]``.
    """
    mb, mw, jb, jw = robot.body_mass, robot.wheel_mass, robot.body_inertia, robot.wheel_inertia
    r, L, g = robot.wheel_radius, robot.com_height, robot.gravity
    ke, km, R, b = robot.motor_ke, robot.motor_km, robot.motor_resistance, robot.motor_friction
    den = 2 * (jb * jw + jw * L ** 2 * mb + jb * mw * r ** 2 + L ** 2 * mb * mw * r ** 2) \
        + jb * mb * r ** 2
    alpha = 2 * (R * b - ke * km) * (mb * L ** 2 + mb * r * L + jb) / (R * den)           # eq. 49
    beta = -L ** 2 * mb ** 2 * g * r ** 2 / (
        jb * (2 * jw + mb * r ** 2 + 2 * mw * r ** 2) + 2 * jw * L ** 2 * mb
        + 2 * L ** 2 * mb * mw * r ** 2)                                                  # eq. 50
    gamma = 2 * (R * b - ke * km) * (2 * jw + mb * r ** 2 + 2 * mw * r ** 2 + L * mb * r) / (
        R * r * den)                                                                      # eq. 51
    delta = L * mb * g * (2 * jw + mb * r ** 2 + 2 * mw * r ** 2) / (
        2 * jb * jw + 2 * jw * L ** 2 * mb + jb * mb * r ** 2 + 2 * jb * mw * r ** 2
        + 2 * jb * mw * r ** 2 + 2 * L ** 2 * mb * mw * r ** 2)                           # eq. 52
    epsilon = km * r / (R * b - ke * km)                                                  # eq. 53
    return _structured(alpha, beta, gamma, delta, alpha * epsilon, gamma * epsilon, r,
                       -r * gamma, 'report eq. 49-53')


def report_matlab_model(robot) -> LinearModel:
    """The report's Appendix 1 MATLAB script, implemented literally (MATLAB precedence).

    ``alp = (...)/ R*(...)`` divides by R and then MULTIPLIES by the denominator; ``gam`` has a
    leading minus that eq. 51 lacks; ``A(4,4) = -r*alp``.
    """
    mb, mw, jb, jw = robot.body_mass, robot.wheel_mass, robot.body_inertia, robot.wheel_inertia
    r, l, g = robot.wheel_radius, robot.com_height, robot.gravity
    ke, km, R, b = robot.motor_ke, robot.motor_km, robot.motor_resistance, robot.motor_friction
    # alp = (2*(R*b - ke*km)*(mb*l*l + mb*r*l + jb))/ R*(2*(jb*jw + ...)+jb*mb*r*r);
    alp = (2 * (R * b - ke * km) * (mb * l * l + mb * r * l + jb)) / R * (
        2 * (jb * jw + jw * l * l * mb + jb * mw * r * r + l * l * mb * mw * r * r) + jb * mb * r * r)
    bet = (-l * l * mb * mb * g * r * r) / (
        jb * (2 * jw + mb * r * r + 2 * mw * r * r) + 2 * jw * l * l * mb + 2 * l * l * mb * mw * r * r)
    gam = (-2 * (R * b - ke * km) * (2 * jw + mb * r * r + 2 * mw * r * r + l * mb * r)) / (
        R * r * (2 * (jb * jw + jw * l * l * mb + jb * mw * r * r + l * l * mb * mw * r * r)
                 + jb * mb * r * r))
    delt = (l * mb * g * (2 * jw + mb * r * r + 2 * mw * r * r)) / (
        2 * jb * jw + 2 * jw * l * l * mb + jb * mb * r * r + 2 * jb * mw * r * r
        + 2 * l * l * mb * mw * r * r)
    chi = (km * r) / (R * b - ke * km)
    return _structured(alp, bet, gam, delt, alp * chi, gam * chi, r, -r * alp, 'report MATLAB')


# --------------------------------------------------------------------------------------------
# Nonlinear model


def motor_voltage(command_voltage: float, robot, dead_zone: float = 0.0) -> float:
    """The voltage the motors get: clamped to +-supply, zero below ``dead_zone`` [V]."""
    v = float(np.clip(command_voltage, -robot.supply_voltage, robot.supply_voltage))
    if abs(v) < dead_zone:
        return 0.0
    return v


def nonlinear_derivatives(state, voltage: float, robot, saturate: bool = True) -> np.ndarray:
    """Time derivative of ``[x, x_dot, theta, theta_dot]`` of the full nonlinear plant.

    Parameters
    ----------
    state : array_like, shape (4,)
        ``[x, x_dot, theta, theta_dot]`` in m, m/s, rad, rad/s.
    voltage : float
        Commanded voltage on both motors [V]; clamped to +-``robot.supply_voltage`` when
        ``saturate`` (the H-bridge cannot give more than the battery).
    robot : RobotParams

    Returns
    -------
    ndarray, shape (4,)
    """
    x, xd, th, thd = np.asarray(state, dtype=float).reshape(4)
    v = motor_voltage(voltage, robot) if saturate else float(voltage)
    m11, m12, m22, mgl = _masses(robot)
    kv, kw = _motor_coefficients(robot)
    r = robot.wheel_radius
    w = xd / r - thd                               # wheel speed relative to the body
    tau = kv * v - kw * w                          # both motors, on the wheels
    c, s = math.cos(th), math.sin(th)
    # [m11, m12 c; m12 c, m22] [x_dd, th_dd] = [tau/r + m12 s th_d^2, mgl s - tau]
    a11, a12, a22 = m11, m12 * c, m22
    f1 = tau / r + m12 * s * thd * thd
    f2 = mgl * s - tau
    det = a11 * a22 - a12 * a12
    xdd = (a22 * f1 - a12 * f2) / det
    thdd = (a11 * f2 - a12 * f1) / det
    return np.array([xd, xdd, thd, thdd])


def rk4_step(state, voltage: float, dt: float, robot, saturate: bool = True) -> np.ndarray:
    """One classical Runge-Kutta step of :func:`nonlinear_derivatives` with constant voltage."""
    s = np.asarray(state, dtype=float)
    k1 = nonlinear_derivatives(s, voltage, robot, saturate)
    k2 = nonlinear_derivatives(s + 0.5 * dt * k1, voltage, robot, saturate)
    k3 = nonlinear_derivatives(s + 0.5 * dt * k2, voltage, robot, saturate)
    k4 = nonlinear_derivatives(s + dt * k3, voltage, robot, saturate)
    return s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def numeric_linearization(robot, eps: float = 1e-6):
    """A and B by central finite differences of :func:`nonlinear_derivatives` about rest."""
    x0 = np.zeros(4)
    A = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = eps
        A[:, j] = (nonlinear_derivatives(x0 + e, 0.0, robot)
                   - nonlinear_derivatives(x0 - e, 0.0, robot)) / (2 * eps)
    B = ((nonlinear_derivatives(x0, eps, robot) - nonlinear_derivatives(x0, -eps, robot))
         / (2 * eps)).reshape(4, 1)
    return A, B


def continuous_to_discrete(A, B, period: float):
    """ZOH discretisation by the matrix exponential of ``[[A, B], [0, 0]] * period``."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = A.shape[0], B.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = B
    e = scipy.linalg.expm(big * period)
    return e[:n, :n], e[:n, n:]
