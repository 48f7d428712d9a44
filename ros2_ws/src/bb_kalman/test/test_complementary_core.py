"""Unit tests of the complementary filter core (bb_kalman.complementary): no ROS graph."""

import math

import numpy as np
import pytest

from bb_kalman.complementary import (
    DEFAULT_TIME_CONSTANT, ComplementaryTilt, beta_from_tau, tau_for_gain, tau_from_beta)
from bb_kalman.tilt_kalman import steady_state_gain

DT = 0.005
G = 9.81


def accel_of(theta):
    return -G * math.sin(theta), G * math.cos(theta)


def test_beta_and_tau_are_equation_33_both_ways():
    for tau in (0.01, 0.0844, 0.5, 3.0):
        for dt in (0.001, 0.005, 0.02):
            beta = beta_from_tau(tau, dt)
            assert 0.0 < beta < 1.0
            assert beta * dt / (1.0 - beta) == pytest.approx(tau, rel=1e-12)   # eq. 33
            assert tau_from_beta(beta, dt) == pytest.approx(tau, rel=1e-12)
    with pytest.raises(ValueError):
        tau_from_beta(1.0, DT)


def test_default_time_constant_matches_the_kalman_bandwidth_at_200hz():
    """Tuning rule: 1 - beta equals the report's Kalman filter's steady-state K0 at 200 Hz."""
    (k0, _), _ = steady_state_gain(DT)
    tau = tau_for_gain(k0, DT)
    assert 1.0 - beta_from_tau(tau, DT) == pytest.approx(k0, rel=1e-12)
    assert DEFAULT_TIME_CONSTANT == pytest.approx(tau, rel=1e-3), \
        f'default tau {DEFAULT_TIME_CONSTANT} s, rule gives {tau:.5f} s (K0 = {k0:.5f})'


def test_accelerometer_step_response_is_first_order_with_time_constant_tau():
    tau = 0.2
    cf = ComplementaryTilt(time_constant=tau)
    cf.initialise(0.0, 0.0)
    step = math.radians(10.0)
    beta = beta_from_tau(tau, DT)
    out = []
    for k in range(1, 401):
        cf.step(0.0, step, DT)                 # the gyro sees nothing, the accelerometer a step
        out.append(cf.angle)
        assert cf.angle == pytest.approx(step * (1.0 - beta ** k), abs=1e-14)   # closed form
    frac = np.array(out) / step
    t63 = (np.argmax(frac >= 1.0 - math.exp(-1.0)) + 1) * DT
    assert abs(t63 - tau) <= 2 * DT, f'63 % reached after {t63:.3f} s, tau = {tau} s'


def test_consistent_gyro_and_accelerometer_pass_through_unchanged():
    """Complementary: low-pass(acc) + high-pass(gyro) = identity on a signal both see."""
    cf = ComplementaryTilt(time_constant=DEFAULT_TIME_CONSTANT)
    bias = 0.03
    w, a = 2 * math.pi * 1.3, 0.4
    cf.initialise(0.0, bias)
    worst = 0.0
    for k in range(1, 2001):
        t = k * DT
        # exact gyro: the increment of the angle over the step, as an average rate
        rate = (a * math.sin(w * t) - a * math.sin(w * (t - DT))) / DT
        cf.step(rate + bias, a * math.sin(w * t), DT)
        worst = max(worst, abs(cf.angle - a * math.sin(w * t)))
    assert worst < 1e-12, f'output differs from the common signal by {worst:.3g} rad'


def test_stationary_initialisation_and_variance():
    rng = np.random.default_rng(5)
    tilt, bias = math.radians(4.0), math.radians(-1.2)
    sa, sg = math.radians(0.22), math.radians(0.05)
    cf = ComplementaryTilt(init_samples=50)
    for k in range(49):
        assert not cf.update(bias + rng.normal(0, sg), *accel_of(tilt + rng.normal(0, sa)), DT)
    assert cf.update(bias + rng.normal(0, sg), *accel_of(tilt + rng.normal(0, sa)), DT)
    assert abs(cf.angle - tilt) < 4 * sa / math.sqrt(50)
    assert abs(cf.bias - bias) < 4 * sg / math.sqrt(50)
    assert cf.stats.theta_acc_var == pytest.approx(sa ** 2, rel=0.5)   # 50 samples: rough
    # steady-state variance: predicted (from a long start-up) vs measured on a stationary run
    cf = ComplementaryTilt(init_samples=4000)
    while not cf.update(bias + rng.normal(0, sg), *accel_of(tilt + rng.normal(0, sa)), DT):
        pass
    assert cf.stats.theta_acc_var == pytest.approx(sa ** 2, rel=0.1)
    out = []
    for k in range(20000):
        cf.update(bias + rng.normal(0, sg), *accel_of(tilt + rng.normal(0, sa)), DT)
        out.append(cf.angle)
    measured = float(np.var(out[1000:]))
    predicted = cf.angle_variance - DEFAULT_TIME_CONSTANT ** 2 * cf.bias_variance
    assert measured == pytest.approx(predicted, rel=0.2), \
        f'noise variance {measured:.3g} rad^2 measured, {predicted:.3g} predicted'


def test_invalid_time_constant_is_refused():
    for bad in (0.0, -0.1, math.nan, math.inf):
        with pytest.raises(ValueError):
            ComplementaryTilt(time_constant=bad)
        cf = ComplementaryTilt()
        with pytest.raises(ValueError):
            cf.time_constant = bad
        assert cf.time_constant == DEFAULT_TIME_CONSTANT
