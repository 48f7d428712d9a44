"""LQR gains against closed forms and against python-control."""

import math

import control
import numpy as np
import pytest

from bb_description.robot_params import load_robot_params

from bb_control import lqr
from bb_description.linear_model import linearized_model


@pytest.mark.parametrize('q,r', [(1.0, 1.0), (4.0, 1.0), (1.0, 9.0), (2.5, 0.1)])
def test_scalar_integrator_closed_form(q, r):
    d = lqr.lqr([[0.0]], [[1.0]], [[q]], r)
    assert d.K[0, 0] == pytest.approx(math.sqrt(q / r), rel=1e-10), d.K
    assert d.closed_loop_poles[0].real == pytest.approx(-math.sqrt(q / r), rel=1e-10)


@pytest.mark.parametrize('q,r', [(1.0, 1.0), (3.0, 0.5)])
def test_scalar_discrete_closed_form(q, r):
    """x[k+1] = x[k] + u[k]: s = q + s - s^2/(r + s) -> s = (q + sqrt(q^2 + 4 q r)) / 2."""
    s = (q + math.sqrt(q * q + 4 * q * r)) / 2
    d = lqr.dlqr([[1.0]], [[1.0]], [[q]], r)
    assert d.S[0, 0] == pytest.approx(s, rel=1e-10)
    assert d.K[0, 0] == pytest.approx(s / (r + s), rel=1e-10), d.K


def test_double_integrator_closed_form():
    """x_dd = u, Q = I, R = 1: K = [1, sqrt(3)]."""
    d = lqr.lqr([[0, 1], [0, 0]], [[0], [1]], [1, 1], 1)
    assert np.allclose(d.K, [[1.0, math.sqrt(3.0)]], rtol=1e-10), d.K


@pytest.fixture(scope='module')
def plant():
    return linearized_model(load_robot_params())


@pytest.mark.parametrize('q_diag,r', [((1, 1, 1, 1), 1.0), ((10, 1, 100, 1), 0.5)])
def test_continuous_gain_equals_python_control(plant, q_diag, r):
    ours = lqr.design_continuous(plant, q_diag, r)
    K, S, E = control.lqr(plant.A, plant.B, np.diag(q_diag), r)
    assert np.allclose(ours.K, K, rtol=1e-6), (ours.K, K)
    assert np.allclose(ours.S, S, rtol=1e-6)
    assert np.allclose(np.sort_complex(ours.closed_loop_poles), np.sort_complex(E), rtol=1e-6)
    assert np.all(ours.closed_loop_poles.real < 0), ours.closed_loop_poles


@pytest.mark.parametrize('period', [0.005, 0.01])
def test_discrete_gain_equals_python_control(plant, period):
    ours = lqr.design_discrete(plant, period)
    sysd = control.c2d(control.ss(plant.A, plant.B, plant.C, plant.D), period, method='zoh')
    K, S, E = control.dlqr(sysd.A, sysd.B, np.eye(4), 1.0)
    assert np.allclose(ours.K, K, rtol=1e-6), (ours.K, K)
    assert np.all(np.abs(ours.closed_loop_poles) < 1), ours.closed_loop_poles
    # the discrete gain tends to the continuous one as the period shrinks... only with
    # weights scaled by the period; with the report's per-sample weights they stay close:
    cont = lqr.design_continuous(plant)
    assert np.allclose(ours.K, cont.K, rtol=0.2), (ours.K, cont.K)


def test_gain_sign_convention(plant):
    """u = -K x: a forward lean (theta > 0) asks for a forward (positive) voltage."""
    K = lqr.design_continuous(plant).K.ravel()
    assert K[2] < 0 and K[3] < 0, K
    assert abs(K[0]) == pytest.approx(1.0, rel=1e-6), K   # sqrt(q_x / r) for a free integrator


@pytest.mark.parametrize('q,r,match', [
    ((1, 1, 1), 1.0, '4 entries'),
    ((1, -1, 1, 1), 1.0, 'semidefinite'),
    ((1, 1, 1, 1), 0.0, 'positive definite'),
    ((1, 1, 1, 1), -2.0, 'positive definite'),
    ((1, float('nan'), 1, 1), 1.0, 'finite'),
    (np.array([[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), 1.0, 'symmetric'),
])
def test_bad_weights_are_refused(plant, q, r, match):
    with pytest.raises(ValueError, match=match):
        lqr.design_continuous(plant, q, r)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match='square'):
        lqr.lqr(np.zeros((2, 3)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match='rows'):
        lqr.lqr(np.zeros((2, 2)), np.zeros((3, 1)), [1, 1], 1)


def test_duty_clamp():
    assert lqr.voltage_to_duty(6.0, 12.0) == 0.5
    assert lqr.voltage_to_duty(30.0, 12.0) == 1.0
    assert lqr.voltage_to_duty(-30.0, 12.0) == -1.0
    assert lqr.voltage_to_duty(float('nan'), 12.0) == 0.0
