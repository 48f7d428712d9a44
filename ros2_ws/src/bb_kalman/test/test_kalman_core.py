"""Unit tests of the report's Kalman filter core (bb_kalman.tilt_kalman): no ROS graph.

Synthetic IMU signals are made here (seeded), independent of the simulator. Degree figures in
messages are for reading only; the filter runs in radians.
"""

import math

import numpy as np
import pytest

from bb_kalman.estimator import DEFAULT_INIT_SAMPLES
from bb_kalman.tilt_kalman import (
    DEFAULT_P0, DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R, DEG2, REPORT_P0_CASE1_DEG,
    REPORT_P0_CASE2_DEG, REPORT_Q_ANGLE_DEG, REPORT_Q_GYRO_DEG, REPORT_R_DEG, TiltKalman, TiltKalmanMatrix,
    steady_state_gain)

DT = 0.005                      # the report's loop: 200 Hz
G = 9.81
ACC_SIGMA = math.radians(math.sqrt(REPORT_R_DEG))   # accelerometer-angle noise of the report's R
GYRO_SIGMA = math.radians(0.05)                   # deg/s white gyro noise per sample


def accel_of(theta):
    """Specific force (ax, az) of a sensor at rest tilted by theta (body frame)."""
    return -G * math.sin(theta), G * math.cos(theta)


def test_scalar_form_equals_matrix_form_on_long_random_run():
    rng = np.random.default_rng(20170512)
    scalar = TiltKalman(q_angle=3e-4, q_bias=2e-5, r=4e-4)
    matrix = TiltKalmanMatrix(q_angle=3e-4, q_bias=2e-5, r=4e-4)
    scalar.initialise(0.3, -0.02, p0=0.7)
    matrix.initialise(0.3, -0.02, 0.7)
    worst = 0.0
    n = 50_000
    rates = rng.normal(0.0, 2.0, n)
    angles = rng.normal(0.0, 0.5, n)
    dts = rng.uniform(0.001, 0.02, n)          # jittered sample periods
    for k in range(n):
        if k == n // 2:                        # a run-time retune reaches both the same way
            scalar.set_tuning(q_angle=1e-3, r=1e-4)
            matrix.q[0], matrix.R[0, 0] = 1e-3, 1e-4
        scalar.step(rates[k], angles[k], dts[k])
        matrix.step(rates[k], angles[k], dts[k])
        d = max(abs(scalar.angle - matrix.angle), abs(scalar.bias - matrix.bias),
                float(np.max(np.abs(np.array(scalar.P) - matrix.P))),
                float(np.max(np.abs(np.array(scalar.gain) - matrix.K))))
        worst = max(worst, d)
    assert worst < 1e-12, f'scalar and matrix forms differ by up to {worst:.3g} over {n} steps'


def test_default_tuning_is_the_seeds_in_radians():
    assert DEFAULT_Q_ANGLE == pytest.approx(0.03 * (math.pi / 180) ** 2, rel=1e-15)
    assert DEFAULT_Q_BIAS == pytest.approx(0.01 * (math.pi / 180) ** 2, rel=1e-15)
    assert DEFAULT_R == pytest.approx(0.05 * (math.pi / 180) ** 2, rel=1e-15)
    assert DEFAULT_P0 == pytest.approx(5.0 * (math.pi / 180) ** 2, rel=1e-15)
    assert DEFAULT_INIT_SAMPLES == 50


def test_unit_conversion_keeps_the_gain_and_scales_the_output():
    """Degree filter with the report's numbers vs radian filter with them times (pi/180)^2."""
    rng = np.random.default_rng(7)
    deg = TiltKalman(REPORT_Q_ANGLE_DEG, REPORT_Q_GYRO_DEG, REPORT_R_DEG)
    rad = TiltKalman(DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R)
    deg.initialise(3.0, 0.4, p0=REPORT_P0_CASE1_DEG)
    rad.initialise(math.radians(3.0), math.radians(0.4), p0=REPORT_P0_CASE1_DEG * DEG2)
    worst_gain = worst_angle = worst_p = 0.0
    for _ in range(20_000):
        u, z, dt = rng.normal(0, 30.0), rng.normal(0, 10.0), rng.uniform(0.004, 0.006)
        deg.step(u, z, dt)
        rad.step(math.radians(u), math.radians(z), dt)
        worst_gain = max(worst_gain, abs(deg.k0 - rad.k0), abs(deg.k1 - rad.k1))
        worst_angle = max(worst_angle, abs(math.radians(deg.angle) - rad.angle))
        worst_p = max(worst_p, abs(deg.p00 * DEG2 - rad.p00) / rad.p00)
    assert worst_gain < 1e-12, f'gains differ by {worst_gain:.3g}'
    assert worst_angle < 1e-12, f'radian output != degree output * pi/180 by {worst_angle:.3g} rad'
    assert worst_p < 1e-9, f'P00 not scaled by (pi/180)^2: relative error {worst_p:.3g}'
    # and the steady-state gain is one number for both unit systems
    k_deg, _ = steady_state_gain(DT, REPORT_Q_ANGLE_DEG, REPORT_Q_GYRO_DEG, REPORT_R_DEG)
    k_rad, _ = steady_state_gain(DT)
    assert k_deg == pytest.approx(k_rad, abs=1e-12)


def test_steady_state_gain_at_200hz():
    (k0, k1), p = steady_state_gain(DT)
    # the filter itself, run from P0 = case 1 for 20 s, ends at the same gain
    kf = TiltKalman(p0=REPORT_P0_CASE1_DEG * DEG2)
    kf.initialise(0.0, 0.0)
    for _ in range(4000):
        kf.step(0.0, 0.0, DT)
    assert kf.k0 == pytest.approx(k0, rel=1e-6) and kf.k1 == pytest.approx(k1, rel=1e-6)
    assert 0.0 < k0 < 1.0 and k1 < 0.0, f'K = ({k0}, {k1})'
    assert k0 == pytest.approx(0.05595, abs=5e-5), f'K0 = {k0:.5f}'


def _stationary_run(seed, tilt, bias, seconds=5.0):
    rng = np.random.default_rng(seed)
    n = int(round(seconds / DT))
    acc = tilt + rng.normal(0.0, ACC_SIGMA, n)
    gyro = bias + rng.normal(0.0, GYRO_SIGMA, n)
    return acc, gyro


def test_case1_large_p0_zero_state_converges_within_0p2s():
    """Report Figure 8: P0 = 10 (deg^2) and a zero state on a sensor tilted 10 deg."""
    tilt, bias = math.radians(10.0), math.radians(0.5)
    acc, gyro = _stationary_run(1, tilt, bias)
    kf = TiltKalman(p0=REPORT_P0_CASE1_DEG * DEG2)
    kf.initialise(0.0, 0.0)
    err = np.empty(acc.size)
    for k in range(acc.size):
        kf.step(gyro[k], acc[k], DT)
        err[k] = abs(kf.angle - tilt)
    tol = math.radians(0.5)
    outside = np.nonzero(err > tol)[0]
    settle = 0.0 if outside.size == 0 else (outside[-1] + 1) * DT
    assert settle <= 0.2, f'case 1 took {settle:.3f} s to stay within 0.5 deg (report: about 0.2 s)'
    assert math.degrees(err[0]) < 10.0, 'the first step did not move towards the accelerometer'
    # P takes far longer than the angle (report: about 2 s): P00 within 5 % of steady state
    (_, _), p_ss = steady_state_gain(DT)
    kf2 = TiltKalman(p0=REPORT_P0_CASE1_DEG * DEG2)
    kf2.initialise(0.0, 0.0)
    p00 = np.empty(acc.size)
    for k in range(acc.size):
        kf2.step(gyro[k], acc[k], DT)
        p00[k] = kf2.p00
    off = np.nonzero(np.abs(p00 - p_ss[0][0]) > 0.05 * p_ss[0][0])[0]
    p_settle = (off[-1] + 1) * DT
    assert 0.2 < p_settle < 3.0, f'P00 settled (5 %) after {p_settle:.2f} s'


def test_case2_small_p0_good_initial_state_starts_on_target():
    """Report Figure 9: P0 = 0.05 (deg^2), angle from the accelerometer, bias from 50 samples."""
    tilt, bias = math.radians(-7.0), math.radians(0.8)
    acc, gyro = _stationary_run(2, tilt, bias)
    kf = TiltKalman(p0=REPORT_P0_CASE2_DEG * DEG2)
    for k in range(DEFAULT_INIT_SAMPLES - 1):
        assert not kf.update(gyro[k], *accel_of(acc[k]), DT), f'estimate before sample {k + 1}'
    k = DEFAULT_INIT_SAMPLES - 1
    assert kf.update(gyro[k], *accel_of(acc[k]), DT)
    first = abs(kf.angle - tilt)
    assert abs(kf.bias - bias) < 4 * GYRO_SIGMA / math.sqrt(DEFAULT_INIT_SAMPLES), \
        f'initial bias {math.degrees(kf.bias):.4f} deg/s, true {math.degrees(bias):.4f}'
    worst = first
    for k in range(DEFAULT_INIT_SAMPLES, acc.size):
        kf.update(gyro[k], *accel_of(acc[k]), DT)
        worst = max(worst, abs(kf.angle - tilt))
    assert math.degrees(first) < 0.15, f'first estimate {math.degrees(first):.3f} deg off'
    assert math.degrees(worst) < 0.3, f'case 2 strayed {math.degrees(worst):.3f} deg from target'


def _square_wave(seed, half=1.0, cycles=6, amp=math.radians(10.0), ramp=0.02,
                 gyro_clip=math.radians(250.0), bias=math.radians(0.5)):
    """A hand-made square wave as on the report's rig: +-amp, each edge a ramp of ``ramp`` s.

    The edges (1000 deg/s) are faster than the gyro's range (clipped at 250 deg/s, the range
    the report's sketch actually configured), so part of each step reaches the filter only
    through the accelerometer: the part whose speed R and Q_angle set.
    """
    rng = np.random.default_rng(seed)
    n_half = int(round(half / DT))
    n_ramp = int(round(ramp / DT))
    theta, rate = [], []
    level = amp
    for k in range(2 * cycles):
        target = amp if k % 2 == 0 else -amp
        for i in range(n_half):
            if k > 0 and i < n_ramp:
                theta.append(level + (target - level) * (i + 1) / n_ramp)
                rate.append((target - level) / ramp)
            else:
                theta.append(target)
                rate.append(0.0)
        level = target
    theta, rate = np.array(theta), np.array(rate)
    gyro = np.clip(rate, -gyro_clip, gyro_clip) + bias + rng.normal(0, GYRO_SIGMA, theta.size)
    acc = theta + rng.normal(0.0, ACC_SIGMA, theta.size)
    return theta, gyro, acc, bias, n_half


def _rise_and_noise(q_angle=DEFAULT_Q_ANGLE, r=DEFAULT_R, seed=3):
    """Median 10-90 % rise time [s] of the edges and output noise [rad] on the plateaus."""
    theta, gyro, acc, bias, n_half = _square_wave(seed)
    kf = TiltKalman(q_angle=q_angle, r=r)
    kf.initialise(acc[0], bias)
    out = np.empty(theta.size)
    for k in range(theta.size):
        kf.step(gyro[k], acc[k], DT)
        out[k] = kf.angle
    rises, noise = [], []
    for e in range(1, theta.size // n_half):
        i0 = e * n_half
        seg = out[i0:i0 + n_half]
        before, target = theta[i0 - 1], theta[i0 + n_half - 1]
        frac = (seg - before) / (target - before)
        rises.append((np.argmax(frac >= 0.9) - np.argmax(frac >= 0.1)) * DT
                     if frac.max() >= 0.9 else math.inf)
        tail = seg[int(0.6 * n_half):]          # plateau: the last 40 % of the half period
        x = np.arange(tail.size)
        noise.append(np.std(tail - np.polyval(np.polyfit(x, tail, 2), x)))  # slow trend removed
    return float(np.median(rises)), float(np.sqrt(np.mean(np.square(noise))))


def test_r_and_q_angle_trade_speed_for_smoothness_on_a_square_wave():
    """Report Figures 10-13: larger R or smaller Q_angle -> slower, smoother; and vice versa."""
    base = _rise_and_noise()
    runs = {
        'R x10': _rise_and_noise(r=10 * DEFAULT_R),
        'R /10': _rise_and_noise(r=DEFAULT_R / 10),
        'Q_angle x10': _rise_and_noise(q_angle=10 * DEFAULT_Q_ANGLE),
        'Q_angle /10': _rise_and_noise(q_angle=DEFAULT_Q_ANGLE / 10),
    }
    report = '; '.join(f'{k}: rise {v[0]:.3f} s, noise {math.degrees(v[1]):.4f} deg'
                       for k, v in {'report tuning': base, **runs}.items())
    for slow in ('R x10', 'Q_angle /10'):
        rise, noise = runs[slow]
        assert rise > 1.5 * base[0] and noise < base[1], \
            f'{slow} not slower and smoother: {report}'
    for fast in ('R /10', 'Q_angle x10'):
        rise, noise = runs[fast]
        assert rise < base[0] / 1.5 and noise > base[1], f'{fast} not faster and noisier: {report}'
    assert math.isfinite(base[0]) and base[0] < 0.3, report
    assert base[1] < ACC_SIGMA / 3, \
        f'the report tuning filters too little of the accelerometer: {report}'


def test_bias_estimate_converges_to_a_constant_gyro_bias():
    """Start with a zero bias (case 1) while the sensor swings; the filter finds the bias."""
    rng = np.random.default_rng(11)
    bias = math.radians(2.0)
    n = int(round(20.0 / DT))
    t = np.arange(n) * DT
    theta = math.radians(10.0) * np.sin(2 * math.pi * 0.5 * t)
    rate = math.radians(10.0) * 2 * math.pi * 0.5 * np.cos(2 * math.pi * 0.5 * t)
    gyro = rate + bias + rng.normal(0, GYRO_SIGMA, n)
    acc = theta + rng.normal(0, ACC_SIGMA, n)
    kf = TiltKalman(p0=REPORT_P0_CASE1_DEG * DEG2)
    kf.initialise(0.0, 0.0)
    est = np.empty(n)
    ang = np.empty(n)
    for k in range(n):
        kf.step(gyro[k], acc[k], DT)
        est[k] = kf.bias
        ang[k] = kf.angle
    err_end = abs(np.mean(est[-int(2.0 / DT):]) - bias)
    off = np.nonzero(np.abs(est - bias) > 0.1 * bias)[0]
    settle = (off[-1] + 1) * DT if off.size else 0.0
    assert err_end < 0.03 * bias, \
        f'bias estimate {math.degrees(np.mean(est[-400:])):.4f} deg/s, true 2.0000 deg/s'
    assert settle < 10.0, f'bias took {settle:.2f} s to stay within 10 %'
    # with the bias found, the angle is far better than the accelerometer's
    rms = float(np.sqrt(np.mean((ang[-400:] - theta[-400:]) ** 2)))
    assert rms < ACC_SIGMA / 2, \
        f'angle RMS error {math.degrees(rms):.4f} deg, accelerometer {math.degrees(ACC_SIGMA):.4f}'


def test_invalid_tuning_is_refused():
    for bad in (0.0, -1e-6, math.nan, math.inf):
        with pytest.raises(ValueError):
            TiltKalman(r=bad)
        with pytest.raises(ValueError):
            TiltKalman().set_tuning(q_angle=bad)
    kf = TiltKalman()
    kf.initialise(0.0, 0.0)
    with pytest.raises(ValueError):
        kf.update(0.0, 0.0, G, 0.0)           # dt must be > 0 once running
    with pytest.raises(ValueError):
        kf.update(math.nan, 0.0, G, DT)       # bad input never reaches the state
    assert kf.angle == 0.0 and math.isfinite(kf.p00)
