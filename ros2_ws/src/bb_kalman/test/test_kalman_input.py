"""Unit tests of the input side shared by both estimators: accelerometer angle, sample check,
stamps, re-initialisation (bb_kalman.accel_angle, bb_kalman.estimator.EstimatorRunner)."""

import math

import numpy as np
import pytest

from bb_kalman.accel_angle import (
    STANDARD_GRAVITY, accel_limit, accel_pitch, check_sample, gyro_limit)
from bb_kalman.complementary import ComplementaryTilt
from bb_kalman.estimator import (
    BACKWARD_RUN_REINIT, BAD_STAMP_RESYNC, EV_BAD_STAMP, EV_GAP, EV_INIT, EV_NONFINITE, EV_OUTPUT, EV_REINIT_BACK, EV_REINIT_GAP,
    EV_SATURATED, EV_STALE, EstimatorRunner)
from bb_kalman.tilt_kalman import TiltKalman

G = 9.81
PERIOD_NS = 5_000_000


def accel_of(theta):
    return (-G * math.sin(theta), 0.0, G * math.cos(theta))


@pytest.mark.parametrize('theta', [-3.0, -1.2, -0.3, 0.0, 0.2, 1.0, 2.5])
def test_accel_pitch_is_the_tilt_forward_positive(theta):
    ax, _, az = accel_of(theta)
    assert accel_pitch(ax, az) == pytest.approx(theta, abs=1e-12)
    # leaning forward (+x) the specific force points backwards along x: ax < 0, theta > 0
    assert accel_pitch(-1.0, 9.0) > 0
    assert accel_pitch(0.0, 0.0) == 0.0


def test_check_sample_nonfinite_and_saturated():
    gl, al = gyro_limit(1000.0), accel_limit(2.0)
    assert al == pytest.approx(0.999 * 2 * STANDARD_GRAVITY)
    assert gl == pytest.approx(0.999 * math.radians(1000.0))
    ok = ((0.01, -0.2, 0.0), (0.1, 0.0, G))
    assert check_sample(*ok, gl, al) is None
    for i in range(3):
        for bad in (math.nan, math.inf, -math.inf):
            g = list(ok[0]); g[i] = bad
            a = list(ok[1]); a[i] = bad
            assert check_sample(g, ok[1], gl, al) == 'nonfinite'
            assert check_sample(ok[0], a, gl, al) == 'nonfinite'
        g = list(ok[0]); g[i] = -math.radians(1000.0)               # clipped at -full scale
        a = list(ok[1]); a[i] = 32767 / 16384 * STANDARD_GRAVITY   # clipped at +32767 LSB
        assert check_sample(g, ok[1], gl, al) == 'saturated'
        assert check_sample(ok[0], a, gl, al) == 'saturated'
    assert check_sample((0.0, math.radians(990.0), 0.0), (0.0, 0.0, 1.99 * STANDARD_GRAVITY),
                        gl, al) is None


def _runner(kind='kalman', n=5, **kw):
    if kind.startswith('model'):    # the model filter, on ideal motors or the report's drive
        from bb_description.drive_train import REPORT_DRIVE
        from bb_description.robot_params import load_robot_params
        from bb_kalman.model_kalman import ModelKalman
        drive = dict(motor_dead_zone=REPORT_DRIVE.dead_zone,
                     gear_backlash=REPORT_DRIVE.backlash) if kind == 'model, report drive' else {}
        est = ModelKalman(load_robot_params(), init_samples=n, **drive)
    elif kind == 'kalman':
        est = TiltKalman(init_samples=n)
    else:
        est = ComplementaryTilt(init_samples=n)
    return EstimatorRunner(est, **kw)


@pytest.mark.parametrize('kind', ['kalman', 'complementary'])
def test_nothing_before_init_then_estimates_with_corrected_rates(kind):
    r = _runner(kind, n=5)
    bias = (0.01, -0.02, 0.03)
    tilt = 0.2
    for k in range(4):
        assert not r.process(k * PERIOD_NS, bias, accel_of(tilt))
        assert r.last_event == EV_INIT
    assert r.process(4 * PERIOD_NS, bias, accel_of(tilt)) and r.last_event == EV_OUTPUT
    assert r.estimator.angle == pytest.approx(tilt, abs=1e-12)
    assert (r.bias_x, r.estimator.bias, r.bias_z) == pytest.approx(bias, abs=1e-15)
    assert r.process(5 * PERIOD_NS, (0.11, 0.48, 0.03), accel_of(tilt))
    assert (r.rate_x, r.rate_y, r.rate_z) == pytest.approx((0.1, 0.5, 0.0), abs=1e-3)
    assert r.counters['estimated'] == 2 and r.counters['received'] == 6


def test_bad_samples_are_dropped_counted_and_never_reach_the_state():
    r = _runner(n=3)
    for k in range(3):
        r.process(k * PERIOD_NS, (0.0, 0.0, 0.0), accel_of(0.1))
    state = (r.estimator.angle, r.estimator.bias, r.estimator.P)
    t = 3 * PERIOD_NS
    assert not r.process(t, (0.0, math.nan, 0.0), accel_of(0.1)) and r.last_event == EV_NONFINITE
    assert not r.process(t, (0.0, 0.0, 0.0), (math.inf, 0, G)) and r.last_event == EV_NONFINITE
    assert not r.process(t, (0.0, 0.0, 0.0), (0.0, 0.0, 2 * STANDARD_GRAVITY)) \
        and r.last_event == EV_SATURATED
    assert not r.process(t, (math.radians(-1000), 0.0, 0.0), accel_of(0.1)) \
        and r.last_event == EV_SATURATED
    assert (r.estimator.angle, r.estimator.bias, r.estimator.P) == state
    assert r.counters['dropped_nonfinite'] == 2 and r.counters['dropped_saturated'] == 2
    # the next good sample continues normally, with dt from the last *accepted* stamp
    assert r.process(t, (0.0, 0.0, 0.0), accel_of(0.1)) and r.last_event == EV_OUTPUT


def test_saturation_limits_follow_the_configured_ranges():
    r = _runner(n=1, accel_range_g=4.0, gyro_range_dps=2000.0)
    assert r.process(0, (math.radians(1500), 0, 0), (0, 0, 3.0 * STANDARD_GRAVITY))
    r2 = _runner(n=1)
    assert not r2.process(0, (math.radians(1500), 0, 0), (0, 0, G))
    assert r2.last_event == EV_SATURATED
    with pytest.raises(ValueError):
        _runner(accel_range_g=0.0)
    with pytest.raises(ValueError):
        _runner(max_gap=math.nan)


def test_stale_and_out_of_order_stamps_are_dropped():
    r = _runner(n=2)
    r.process(0, (0, 0, 0), accel_of(0.0))
    r.process(PERIOD_NS, (0, 0, 0), accel_of(0.0))
    assert not r.process(PERIOD_NS, (0, 0, 0), accel_of(0.0)) and r.last_event == EV_STALE
    assert not r.process(PERIOD_NS // 2, (0, 0, 0), accel_of(0.0)) and r.last_event == EV_STALE
    assert r.counters['dropped_stale_stamp'] == 2
    assert r.process(2 * PERIOD_NS, (0, 0, 0), accel_of(0.0)) and r.estimator.initialised


def test_a_gap_after_the_start_up_is_coasted_over_and_one_in_it_restarts_it():
    r = _runner(n=3, max_gap=0.05)
    t = 0
    for _ in range(5):
        r.process(t, (0, 0.01, 0), accel_of(0.3))
        t += PERIOD_NS
    assert r.estimator.initialised
    # the same filter stepped once by max_gap from the state before the gap
    ref = TiltKalman(init_samples=1)
    f = r.estimator
    ref.initialise(f.theta, f.b)
    ref.p00, ref.p01, ref.p10, ref.p11 = f.p00, f.p01, f.p10, f.p11
    ref.step(1.01, math.atan2(-accel_of(0.3)[0], accel_of(0.3)[2]), 0.05)
    # samples stop for 0.2 s (40 periods), then resume: an estimate, no re-initialisation;
    # one step of max_gap (the covariance grows, the rate is not extrapolated over 0.2 s)
    t += 40 * PERIOD_NS
    assert r.process(t, (0, 1.01, 0), accel_of(0.3)) and r.last_event == EV_GAP
    assert f.initialised and r.counters['gaps'] == 1 and r.counters['reinit_gap'] == 0
    assert (f.theta, f.b, f.p00, f.p11) == (ref.theta, ref.b, ref.p00, ref.p11)
    # a gap during a start-up restarts it; this sample is its first
    r = _runner(n=3, max_gap=0.05)
    r.process(0, (0, 0, 0), accel_of(0.0))
    r.process(PERIOD_NS, (0, 0, 0), accel_of(0.0))
    t = 40 * PERIOD_NS
    assert not r.process(t, (0, 0.0, 0), accel_of(-0.1)) and r.last_event == EV_REINIT_GAP
    assert not r.estimator.initialised and r.estimator.init_count == 1
    for _ in range(2):
        t += PERIOD_NS
        ok = r.process(t, (0, 0.0, 0), accel_of(-0.1))
    assert ok and r.estimator.angle == pytest.approx(-0.1, abs=1e-12)
    # time jumps back (a sim reset to t = 0)
    assert not r.process(0, (0, 0, 0), accel_of(0.0)) and r.last_event == EV_REINIT_BACK
    assert r.counters['reinit_gap'] == 1 and r.counters['reinit_back'] == 1
    # a reset by less than max_gap is caught after a few older stamps in a row
    r2 = _runner(n=1, max_gap=0.05)
    for k in range(8):
        r2.process(k * PERIOD_NS, (0, 0, 0), accel_of(0.0))
    events = [r2.process(k * PERIOD_NS, (0, 0, 0), accel_of(0.2)) or r2.last_event
              for k in range(BACKWARD_RUN_REINIT)]
    assert events[:-1] == [EV_STALE] * (BACKWARD_RUN_REINIT - 1), events
    assert r2.counters['reinit_back'] == 1 and r2.estimator.angle == pytest.approx(0.2)


@pytest.mark.parametrize('kind', ['kalman', 'complementary', 'model', 'model, report drive'])
def test_output_never_nan_under_random_garbage(kind):
    rng = np.random.default_rng(99)
    r = _runner(kind, n=10)
    r.estimator.init_max_rate_std = 100.0     # the garbage is not stationary; start anyway
    t = 0
    outputs = 0
    for k in range(20000):
        t += int(rng.choice([PERIOD_NS, 0, -PERIOD_NS, 30 * PERIOD_NS, -10**9],
                            p=[0.96, 0.01, 0.01, 0.01, 0.01]))
        g = rng.normal(0, 3.0, 3)
        a = rng.normal(0, 6.0, 3)
        if rng.random() < 0.05:
            g[rng.integers(3)] = rng.choice([math.nan, math.inf, 1e9])
        if rng.random() < 0.05:
            a[rng.integers(3)] = rng.choice([math.nan, -math.inf, 1e9])
        if kind.startswith('model'):     # its other inputs, garbage too (but finite: checked)
            r.estimator.set_command(rng.normal(0.0, 2.0))
            r.estimator.set_wheel_angle(rng.normal(0.0, 10.0))
        if r.process(t, tuple(g), tuple(a)):
            outputs += 1
            e = r.estimator
            vals = (e.angle, e.bias, e.angle_variance, e.bias_variance,
                    r.rate_x, r.rate_y, r.rate_z)
            assert all(math.isfinite(v) for v in vals), f'non-finite output at step {k}: {vals}'
            assert e.angle_variance >= 0.0
    assert outputs > 1000, f'only {outputs} estimates: {r.counters}'


@pytest.mark.parametrize('kind', ['kalman', 'complementary', 'model'])
def test_motion_during_start_up_restarts_it(kind):
    """A robot falling during the start-up must not leave its fall rate as the gyro bias."""
    r = _runner(kind, n=50)
    bias = 0.002
    t = 0
    # the body tips over: rate ramps up from 0 (a fall), the start-up sees it and starts again
    for k in range(50):
        rate = bias + 0.05 * k
        assert not r.process(t, (0.0, rate, 0.0), accel_of(0.05 + 0.0001 * k * k))
        t += PERIOD_NS
    assert r.estimator.init_restarts == 1 and r.estimator.init_count == 0
    # then it lies still on the ground: no start-up on a fallen body, it waits and says so
    rng = np.random.default_rng(4)
    for k in range(50):
        assert not r.process(t, (0.001, bias + rng.normal(0, 1e-3), 0.0), accel_of(1.5))
        t += PERIOD_NS
    assert r.estimator.init_restarts == 2 and 'lying at 86 deg' in r.estimator.waiting
    # picked up and held still: a clean start-up from the 50 next samples
    for k in range(50):
        ok = r.process(t, (0.001, bias + rng.normal(0, 1e-3), 0.0), accel_of(0.1))
        t += PERIOD_NS
    assert ok and r.estimator.bias == pytest.approx(bias, abs=5e-4)
    assert r.bias_x == pytest.approx(0.001, abs=1e-12), \
        'the x bias mixes in samples of the failed start-up'
    assert r.estimator.angle == pytest.approx(0.1, abs=1e-9)
    assert r.estimator.init_restarts == 2


@pytest.mark.parametrize('tilt', [1.0, -1.0, 1.57])
def test_a_start_up_on_a_fallen_body_waits_and_says_why(tilt):
    r = _runner(n=5)
    for k in range(40):
        assert not r.process(k * PERIOD_NS, (0, 0, 0), accel_of(tilt))
    f = r.estimator
    assert not f.initialised and f.init_restarts == 8
    assert 'lying at' in f.waiting and 'beyond 45 deg' in f.waiting, f.waiting
    # picked up and held upright: it starts
    for k in range(40, 45):
        done = r.process(k * PERIOD_NS, (0, 0, 0), accel_of(0.05))
    assert done and f.initialised and f.waiting is None
    assert f.angle == pytest.approx(0.05, abs=1e-6)


def test_a_start_up_on_a_moving_body_says_why():
    r = _runner(n=5)
    for k in range(5):
        r.process(k * PERIOD_NS, (0.5 * (-1) ** k, 0.5 * (-1) ** k, 0), accel_of(0.0))
    assert not r.estimator.initialised and 'body moving' in r.estimator.waiting


def test_a_stamp_is_a_claim_checked_against_the_clock():
    """One sample 1 s old, 0, 0.2 s or 100 s ahead is dropped (counted), never a restart."""
    r = _runner(n=3)
    t = 5 * 10 ** 9
    for _ in range(10):
        assert r.process(t, (0, 0, 0), accel_of(0.1), now_ns=t) or not r.estimator.initialised
        t += PERIOD_NS
    assert r.estimator.initialised
    for bad, event in ((t - 10 ** 9, EV_STALE), (0, EV_STALE), (t + 2 * 10 ** 8, EV_BAD_STAMP),
                       (t + 100 * 10 ** 9, EV_BAD_STAMP)):
        assert not r.process(bad, (0, 0, 0), accel_of(0.1), now_ns=t)
        assert r.last_event == event
        assert r.process(t, (0, 0, 0), accel_of(0.1), now_ns=t) and r.last_event == EV_OUTPUT
        t += PERIOD_NS
    assert r.counters['dropped_bad_stamp'] == 2 and r.counters['dropped_stale_stamp'] == 2
    assert r.counters['reinit_back'] == 0 and r.counters['gaps'] == 0
    # a real stall: the clock moved as much as the stamps: coasted over, not dropped
    t += 3 * 10 ** 8
    assert r.process(t, (0, 0, 0), accel_of(0.1), now_ns=t + 10 ** 7)
    assert r.last_event == EV_GAP
    # late data (the source paused, its stamps did not): taken
    t += PERIOD_NS
    assert r.process(t, (0, 0, 0), accel_of(0.1), now_ns=t + 10 ** 9)
    assert r.last_event == EV_OUTPUT
    # the stamps jumped ahead for good (the source restarted its clock): believed after a few
    now = t + 10 ** 9
    t += 50 * 10 ** 9
    events = []
    for k in range(BAD_STAMP_RESYNC):
        events.append(r.process(t + k * PERIOD_NS, (0, 0, 0), accel_of(0.1),
                                now_ns=now + k * PERIOD_NS) or r.last_event)
    assert events == [EV_BAD_STAMP] * (BAD_STAMP_RESYNC - 1) + [True], events
    # time jumps back with the clock (a replay loop): re-initialised
    assert not r.process(10 ** 9, (0, 0, 0), accel_of(0.1), now_ns=10 ** 9)
    assert r.last_event == EV_REINIT_BACK
