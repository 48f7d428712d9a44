"""Tilt PID: P/D/I terms, anti-windup, saturation, outer loop, bumpless initialisation."""

import math

import pytest

from bb_control.pid import PidGains, TiltPid


def gains(**kw):
    base = dict(kp=10.0, ki=2.0, kd=1.0, i_limit=0.5, output_limit=12.0)
    base.update(kw)
    return PidGains(**base)


def test_terms():
    p = TiltPid(gains(ki=0.0))
    assert p.update(0.1, 0.0, 0.005) == pytest.approx(1.0)
    # derivative from the given rate, not from the angle change
    assert p.update(0.1, 2.0, 0.005) == pytest.approx(1.0 + 2.0)
    p = TiltPid(gains(kp=0.0, kd=0.0, ki=4.0))
    for _ in range(10):
        u = p.update(0.1, 0.0, 0.01)
    assert p.integral == pytest.approx(0.01)
    assert u == pytest.approx(0.04)


def test_output_saturates():
    p = TiltPid(gains(kp=1000.0, ki=0.0))
    assert p.update(0.1, 0.0, 0.005) == 12.0 and p.saturated
    assert p.update(-0.1, 0.0, 0.005) == -12.0 and p.saturated
    assert p.update(0.001, 0.0, 0.005) == pytest.approx(1.0) and not p.saturated


def test_integral_is_clamped_symmetrically():
    p = TiltPid(gains(kp=0.0, kd=0.0, ki=1.0, i_limit=0.3))
    for _ in range(1000):
        p.update(1.0, 0.0, 0.01)
    assert p.integral == pytest.approx(0.3)
    for _ in range(2000):
        p.update(-1.0, 0.0, 0.01)
    assert p.integral == pytest.approx(-0.3)   # not pinned at +limit as constrain(s, 40, 40)


def test_integration_stops_while_saturated():
    p = TiltPid(gains(kp=200.0, ki=5.0, i_limit=10.0))
    for _ in range(500):
        u = p.update(0.2, 0.0, 0.01)         # kp e = 40 V > 12 V: saturated
    assert u == 12.0 and p.saturated
    assert p.integral == 0.0, p.integral
    # unwinding: the first sample with the error reversed leaves saturation at once
    u = p.update(-0.01, 0.0, 0.01)
    assert u == pytest.approx(-2.0 - 5.0 * 0.0001, rel=1e-6), u
    # integrating back towards zero is allowed while saturated
    p.integral = 1.0
    p.update(0.2, -100.0, 0.01)               # saturated negative, error positive
    assert p.integral == pytest.approx(1.0 + 0.002)


def test_outer_loop_leans_back_when_running_forward():
    p = TiltPid(gains(ki=0.0, k_x=0.1, k_v=0.5, max_tilt_ref=0.05))
    assert p.tilt_reference(0.0, 0.04) == pytest.approx(-0.02)
    assert p.tilt_reference(1.0, 0.0) == pytest.approx(-0.05)       # clamped
    # upright but running forward: drive forward (u > 0) so that the body leans back
    assert p.update(0.0, 0.0, 0.005, x=0.0, x_dot=0.04) == pytest.approx(0.2)
    p.reset(x_ref=1.0)
    assert p.tilt_reference(1.0, 0.0) == 0.0


def test_initialize_from_output_is_bumpless():
    p = TiltPid(gains(ki=4.0, i_limit=5.0, k_v=0.2))
    state = [0.1, 0.05, 0.03, -0.2]            # x, x_dot, theta, theta_dot
    residual = p.initialize_from_output(3.3, state)
    assert residual == pytest.approx(0.0, abs=1e-12)
    assert p.update(state[2], state[3], 0.0, state[0], state[1]) == pytest.approx(3.3)
    # what the clamp cannot absorb is returned
    p = TiltPid(gains(ki=1.0, i_limit=0.1))
    residual = p.initialize_from_output(5.0, [0, 0, 0, 0])
    assert residual == pytest.approx(5.0 - 0.1)
    p = TiltPid(gains(ki=0.0))
    assert p.initialize_from_output(2.0, [0, 0, 0.1, 0]) == pytest.approx(1.0)


@pytest.mark.parametrize('field,value,match', [
    ('kp', -1.0, '>= 0'), ('kd', math.nan, 'finite'), ('output_limit', 0.0, '> 0'),
    ('i_limit', math.inf, 'finite')])
def test_bad_gains_refused(field, value, match):
    with pytest.raises(ValueError, match=match):
        gains(**{field: value})


def test_bad_dt_refused():
    with pytest.raises(ValueError, match='dt'):
        TiltPid(gains()).update(0.0, 0.0, -0.1)
