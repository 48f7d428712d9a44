"""The derived model against independent formulations, and the report's equations against it."""

import math

import numpy as np
import pytest

from bb_description.robot_params import load_robot_params

from bb_description import linear_model as model


@pytest.fixture(scope='module')
def robot():
    return load_robot_params()


def test_linear_model_equals_numeric_linearisation_of_nonlinear_model(robot):
    lin = model.linearized_model(robot)
    A, B = model.numeric_linearization(robot)
    assert np.allclose(lin.A, A, rtol=1e-6, atol=1e-6), f'A {lin.A} vs numeric {A}'
    assert np.allclose(lin.B, B, rtol=1e-6, atol=1e-9), f'B {lin.B.T} vs numeric {B.T}'
    assert lin.A.shape == (4, 4) and lin.B.shape == (4, 1)
    assert lin.C.shape == (4, 4) and lin.D.shape == (4, 1)


def test_linear_model_equals_the_hand_expanded_closed_forms(robot):
    lin = model.linearized_model(robot)
    c = model.closed_form_coefficients(robot)
    r = robot.wheel_radius
    expected_A = np.array([[0, 1, 0, 0],
                           [0, c['alpha'], c['beta'], -r * c['alpha']],
                           [0, 0, 0, 1],
                           [0, c['gamma'], c['delta'], -r * c['gamma']]])
    expected_B = np.array([[0], [c['alpha'] * c['epsilon']], [0], [c['gamma'] * c['epsilon']]])
    assert np.allclose(lin.A, expected_A, rtol=1e-12), lin.A
    assert np.allclose(lin.B, expected_B, rtol=1e-12), lin.B


def test_rigid_pendulum_limit(robot):
    """Massless wheels, no motor coupling: the pole is that of a pendulum whose pivot is free
    to slide, sqrt(M g L M_tot / det) (with M_tot = M_b, det = M_b J_b)."""
    p = robot.replace(wheel_mass=1e-9, wheel_inertia=1e-12, motor_km=1e-9, motor_friction=0.0)
    lin = model.linearized_model(p)
    expected = math.sqrt(p.body_mass * p.gravity * p.com_height / p.body_inertia)
    assert lin.unstable_pole() == pytest.approx(expected, rel=1e-4), (lin.poles(), expected)


def test_unstable_pole_and_signs(robot):
    lin = model.linearized_model(robot)
    pole = lin.unstable_pole()
    assert 6.0 < pole < 7.5, f'unstable pole {pole:.3f} 1/s'
    # Leaning forward accelerates the tilt forward and pushes the wheels back.
    assert lin.A[3, 2] > 0 and lin.A[1, 2] < 0
    # A positive voltage drives the wheels forward and throws the body back.
    assert lin.B[1, 0] > 0 and lin.B[3, 0] < 0
    # A pure integrator (x) and the fast motor pole.
    assert np.min(np.abs(lin.poles())) < 1e-9


def test_nonlinear_growth_rate_matches_the_unstable_pole(robot):
    lin = model.linearized_model(robot)
    s = np.array([0.0, 0.0, 1e-4, 0.0])
    dt, t_end = 1e-3, 1.0
    for _ in range(int(t_end / dt)):
        s = model.rk4_step(s, 0.0, dt, robot)
    # after the fast transients the tilt grows as exp(p t): measure the log slope
    s2 = s.copy()
    for _ in range(100):
        s2 = model.rk4_step(s2, 0.0, dt, robot)
    rate = math.log(s2[2] / s[2]) / 0.1
    assert rate == pytest.approx(lin.unstable_pole(), rel=0.01), (rate, lin.unstable_pole())


def test_motor_time_constant(robot):
    lin = model.linearized_model(robot)
    expected = robot.wheel_inertia * robot.motor_resistance / (
        robot.motor_km * robot.motor_ke + robot.motor_friction * robot.motor_resistance)
    assert lin.motor_time_constant() == pytest.approx(expected)
    assert lin.motor_time_constant() == pytest.approx(1.012e-3, rel=1e-3)


def test_discretisation_by_scipy_equals_matrix_exponential(robot):
    lin = model.linearized_model(robot)
    ad, bd = lin.discretize(0.005)
    ad2, bd2 = model.continuous_to_discrete(lin.A, lin.B, 0.005)
    assert np.allclose(ad, ad2, atol=1e-10) and np.allclose(bd, bd2, atol=1e-10)
    with pytest.raises(ValueError, match='period'):
        lin.discretize(0.0)


def test_voltage_is_limited_in_the_nonlinear_model(robot):
    a = model.nonlinear_derivatives([0, 0, 0, 0], 100.0, robot)
    b = model.nonlinear_derivatives([0, 0, 0, 0], robot.supply_voltage, robot)
    assert np.allclose(a, b)
    c = model.nonlinear_derivatives([0, 0, 0, 0], 100.0, robot, saturate=False)
    assert c[1] > b[1] * 5


def test_x_over_v_has_a_non_minimum_phase_zero(robot):
    lin = model.linearized_model(robot)
    z = lin.zeros(0)
    assert np.max(z.real) > 0, z
    expected = math.sqrt(robot.body_mass * robot.gravity * robot.com_height
                         / (robot.body_inertia + robot.body_mass * robot.com_height ** 2
                            + robot.body_mass * robot.com_height * robot.wheel_radius))
    assert np.max(z.real) == pytest.approx(expected, rel=1e-6), (z, expected)


def test_report_equations_and_matlab_script_discrepancies(robot):
    derived = model.linearized_model(robot)
    report = model.report_equations_model(robot)
    matlab = model.report_matlab_model(robot)
    c = model.closed_form_coefficients(robot)
    r = robot.wheel_radius
    # eq. 50 (beta) is right, and so is the MATLAB's.
    assert report.A[1, 2] == pytest.approx(derived.A[1, 2], rel=1e-12)
    assert matlab.A[1, 2] == pytest.approx(derived.A[1, 2], rel=1e-12)
    # B agrees everywhere except eq. 51's sign of gamma (B[3] = gamma eps).
    assert report.B[1, 0] == pytest.approx(derived.B[1, 0], rel=1e-12)
    assert report.B[3, 0] == pytest.approx(-derived.B[3, 0], rel=1e-12)
    # eq. 49/51: the friction b enters as (R b - K_e K_m) instead of -(R b + K_e K_m).
    ratio = (robot.motor_ke * robot.motor_km - robot.motor_resistance * robot.motor_friction) / (
        robot.motor_ke * robot.motor_km + robot.motor_resistance * robot.motor_friction)
    assert report.A[1, 1] == pytest.approx(derived.A[1, 1] * ratio, rel=1e-12)
    assert report.A[3, 1] == pytest.approx(-derived.A[3, 1] * ratio, rel=1e-12)  # and sign
    # eq. 52 repeats 2 J_b M_w r^2 in the denominator: a smaller delta than derived.
    extra = 2 * robot.body_inertia * robot.wheel_mass * r ** 2
    assert report.A[3, 2] == pytest.approx(
        derived.A[3, 2] * c['den'] / (c['den'] + extra), rel=1e-12)
    assert matlab.A[3, 2] == pytest.approx(derived.A[3, 2], rel=1e-12)
    # MATLAB: gam has the derived sign (up to the b sign), alp is wrong by the factor den^2
    # ("/ R*(den)" multiplies by den), and A(4,4) = -r*alp.
    assert matlab.A[3, 1] == pytest.approx(derived.A[3, 1] * ratio, rel=1e-12)
    assert matlab.A[1, 1] == pytest.approx(report.A[1, 1] * c['den'] ** 2, rel=1e-12)
    assert matlab.A[3, 3] == pytest.approx(-r * matlab.A[1, 1], rel=1e-12)
    assert abs(matlab.A[1, 1]) < 1e-6 < abs(derived.A[1, 1])
    # Consequences for the poles.
    assert report.unstable_pole() > 3 * derived.unstable_pole()
    assert np.max(np.abs(matlab.poles().imag)) > 10, matlab.poles()


def test_report_matlab_model_reproduces_the_report_gain(robot):
    """The report's K (eq. 59) is what LQR with Q = I, R = 1 gives for the MATLAB model."""
    import scipy.linalg
    m = model.report_matlab_model(robot)
    S = scipy.linalg.solve_continuous_are(m.A, m.B, np.eye(4), np.eye(1))
    K = (m.B.T @ S).ravel()
    assert np.allclose(K, [1.0000, 0.1129, -37.7177, -1.4959], atol=1e-4), K
