"""Dangerous-but-valid filter tunings are refused with the reason (bb_kalman.tuning), at
start-up and on `ros2 param set`, unless allow_unsafe_tuning (the batch path applies the same:
bb_bringup/test/test_batch.py)."""

import math

import pytest
from bb_common import testing as bbt
from rclpy.parameter import Parameter

from bb_kalman.complementary import DEFAULT_TIME_CONSTANT
from bb_kalman.settings import unsafe_tuning
from bb_kalman.tilt_kalman import DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R, steady_state_gain
from bb_kalman.tuning import (
    MAX_ERROR_TIME_CONSTANT, NOMINAL_PERIOD, complementary_problem, kalman_problem,
    kalman_steady_state, tuning_problem)

DT = NOMINAL_PERIOD


def test_the_riccati_solution_equals_the_filters_own_recursion():
    # two formulations: scipy's DARE against iterating the scalar filter until it settles
    (k0, k1), p_post = steady_state_gain(DT)
    p, k, rho = kalman_steady_state(DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R, DT)
    assert k == pytest.approx([k0, k1], rel=1e-6)
    assert k0 == pytest.approx(0.05595, abs=1e-5)            # the report's K0 at 200 Hz
    tau = -DT / math.log(rho)
    assert 1.0 < tau < 3.0, tau                               # 1.73 s


def test_the_seed_tunings_pass():
    assert kalman_problem(DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R) is None
    assert complementary_problem(DEFAULT_TIME_CONSTANT) is None
    assert tuning_problem('kalman', {}) is None and tuning_problem('complementary', {}) is None
    assert tuning_problem('model', {'bias_walk': 1e-3}) is None
    # 100x either way of the report's Q/R still converges in seconds
    assert kalman_problem(100 * DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R) is None
    assert kalman_problem(DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, 100 * DEFAULT_R) is None


@pytest.mark.parametrize('q_angle, q_bias, r, words', [
    (0.0, DEFAULT_Q_BIAS, DEFAULT_R, 'must be finite and > 0'),
    (DEFAULT_Q_ANGLE, -1e-6, DEFAULT_R, 'must be finite and > 0'),
    (DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, math.nan, 'must be finite and > 0'),
    (1e-300, 1e-300, 1.0, 'no finite solution'),             # underflows: no PD solution
    (1.0, 1e-300, 1e-300, 'no finite solution'),
    (DEFAULT_Q_ANGLE, 1e-20, DEFAULT_R, 'never converges'),   # the bias is never tracked
    (1e-9, 1e-9, 1.0, 'never converges'),                    # 67 s
    (1.0, 1.0, 1e-12, 'accelerometer gain K0'),              # K0 = 1: the accelerometer only
])
def test_kalman_tunings_that_diverge_or_never_converge_are_refused(q_angle, q_bias, r, words):
    problem = kalman_problem(q_angle, q_bias, r)
    assert problem is not None and words in problem, problem


def test_complementary_time_constant_at_or_below_the_period_is_refused():
    assert 'not above the sample period' in complementary_problem(DT)
    assert 'not above the sample period' in complementary_problem(0.001)
    assert complementary_problem(2 * DT) is None
    assert 'never decays' in complementary_problem(MAX_ERROR_TIME_CONSTANT + 1.0)
    assert 'must be finite and > 0' in complementary_problem(0.0)


def test_the_override_and_the_node_names():
    bad = {'q_angle': 1.0, 'q_bias': 1.0, 'r_measure': 1e-12}     # the node's names
    assert 'allow_unsafe_tuning true' in unsafe_tuning('kalman', bad)
    assert unsafe_tuning('kalman', dict(bad, allow_unsafe_tuning=True)) is None


def test_the_node_refuses_a_diverging_tuning_at_start_and_on_param_set(ros_env, test_node):
    with bbt.start_node('bb_kalman', 'complementary_node', ros_env,
                        params={'time_constant': 0.002}) as proc:
        bbt.wait_for(lambda: proc.poll() is not None, 60.0,
                     describe=lambda: 'node did not exit: ' + proc.output()[-500:])
        assert proc.poll() == 2, proc.output()
        assert 'not above the sample period' in proc.output(), proc.output()
    node, executor = test_node
    with bbt.start_node('bb_kalman', 'kalman_node', ros_env) as proc:
        res = bbt.set_parameter(node, executor, '/tilt_estimator', 'q_bias', 1e-20,
                                processes=[proc])
        assert not res.successful and 'never converges' in res.reason, res.reason
        assert 'allow_unsafe_tuning' in res.reason
        res = bbt.set_parameter(node, executor, '/tilt_estimator', 'q_bias', 1e-5,
                                processes=[proc])
        assert res.successful, res.reason                   # a safe change still goes
        res = bbt.set_parameter(node, executor, '/tilt_estimator', 'allow_unsafe_tuning', True,
                                processes=[proc])
        assert res.successful, res.reason
        res = bbt.set_parameter(node, executor, '/tilt_estimator', 'q_bias', 1e-20,
                                processes=[proc])
        assert res.successful, res.reason                   # overridden
