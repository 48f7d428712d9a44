"""Unit tests of the MPU-6050 model (bb_imu.mpu6050): statistics, quantisation, saturation,
bias random walk, determinism. Closed forms are written out here, not taken from the module."""

import math

import numpy as np
import pytest

from bb_imu.mpu6050 import Mpu6050, Mpu6050Config, accel_pitch

G = 9.81            # the sim's gravity (robot.yaml), the at-rest az
G0 = 9.80665        # the chip's g
DEG = math.pi / 180.0
DT = 0.005          # the report's loop: 200 Hz
UPRIGHT = (0.0, 0.0, G)
STILL = (0.0, 0.0, 0.0)


def run(model, n, force=UPRIGHT, rate=STILL, dt=DT):
    acc = np.empty((n, 3))
    gyr = np.empty((n, 3))
    for k in range(n):
        s = model.sample(force, rate, dt)
        acc[k] = s.linear_acceleration
        gyr[k] = s.angular_velocity
    return acc, gyr


def test_default_accel_noise_gives_the_seeds_pitch_variance_in_closed_form():
    cfg = Mpu6050Config()
    sigma = cfg.accel_sigma(DT)                       # rho * sqrt(fs / 2)
    var_pitch_deg2 = (sigma / G / DEG) ** 2           # small-angle: var(ax) / g^2
    assert var_pitch_deg2 == pytest.approx(0.0527, rel=5e-4), var_pitch_deg2
    # ... which is the datasheet's 400 ug/sqrt(Hz) within 0.5 %
    density_ug = cfg.accel_noise_density / G0 * 1e6
    assert density_ug == pytest.approx(400.0, rel=5e-3), density_ug
    # gyro: datasheet 0.005 deg/s/sqrt(Hz)
    assert cfg.gyro_noise_density / DEG == pytest.approx(0.005, rel=1e-4)


def test_stationary_accelerometer_statistics_and_pitch_variance_at_defaults():
    n = 20000
    cfg = Mpu6050Config(seed=3)
    acc, _ = run(Mpu6050(cfg), n)
    sigma_expected = math.sqrt(cfg.accel_variance(DT))   # white noise + LSB^2/12
    mean_tol = 4.0 * sigma_expected / math.sqrt(n)
    std_tol = 4.0 / math.sqrt(2.0 * n)                    # relative sampling error of a std
    for axis, truth in enumerate(UPRIGHT):
        mean = acc[:, axis].mean()
        std = acc[:, axis].std(ddof=1)
        assert abs(mean - truth) < mean_tol, f'axis {axis}: mean {mean:.5f} vs {truth}'
        assert abs(std / sigma_expected - 1.0) < std_tol, (
            f'axis {axis}: std {std:.5f} vs {sigma_expected:.5f} m/s^2')
    var_deg2 = np.var(accel_pitch(acc), ddof=1) / DEG ** 2
    tol = 4.0 * math.sqrt(2.0 / (n - 1))                  # relative sampling error of a variance
    assert abs(var_deg2 / 0.0527 - 1.0) < tol, (
        f'stationary pitch variance {var_deg2:.5f} deg^2 over {n} samples, the report measured 0.0527 '
        f'(tolerance {tol:.1%})')


def test_stationary_gyro_statistics_match_noise_and_constant_bias():
    n = 20000
    bias = (0.01, -0.02, 0.003)
    cfg = Mpu6050Config(seed=5, gyro_bias=bias, gyro_bias_random_walk=0.0)
    _, gyr = run(Mpu6050(cfg), n)
    sigma_expected = math.sqrt(cfg.gyro_variance(DT))
    # 0.005 deg/s/sqrt(Hz) * 10 sqrt(Hz) = 0.05 deg/s white, plus (1/32.8 deg/s)^2/12
    assert cfg.gyro_sigma(DT) / DEG == pytest.approx(0.05, rel=1e-4)
    for axis in range(3):
        mean = gyr[:, axis].mean()
        std = gyr[:, axis].std(ddof=1)
        assert abs(mean - bias[axis]) < 4.0 * sigma_expected / math.sqrt(n), (
            f'axis {axis}: mean {mean:.6f} vs bias {bias[axis]} rad/s')
        assert abs(std / sigma_expected - 1.0) < 4.0 / math.sqrt(2.0 * n), (
            f'axis {axis}: std {std:.3e} vs {sigma_expected:.3e} rad/s')


def test_integrated_gyro_at_rest_drifts_like_the_default_bias_and_walk():
    # Figure 3 of the report: the integrated gyro angle at rest drifts a few degrees in tens of
    # seconds. Defaults: 0.1 deg/s on y -> 2 deg in 20 s, walk spread K t^1.5 / sqrt(3).
    seconds, seeds = 20.0, 16
    n = int(seconds / DT)
    cfg0 = Mpu6050Config()
    drifts = []
    for seed in range(seeds):
        _, gyr = run(Mpu6050(Mpu6050Config(seed=seed)), n)
        drifts.append(gyr[:, 1].sum() * DT / DEG)   # Euler integral, eq. 5 of the report
    drifts = np.array(drifts)
    expected_mean = cfg0.gyro_bias[1] * seconds / DEG
    walk_std = cfg0.gyro_bias_random_walk * seconds ** 1.5 / math.sqrt(3.0) / DEG
    white_std = cfg0.gyro_noise_density * math.sqrt(seconds) / DEG
    spread = math.hypot(walk_std, white_std)
    assert abs(drifts.mean() - expected_mean) < 4.0 * spread / math.sqrt(seeds), (
        f'mean drift {drifts.mean():.3f} deg in {seconds} s vs {expected_mean:.3f} deg')
    ratio = drifts.std(ddof=1) / spread
    assert 0.5 < ratio < 1.6, (
        f'drift spread {drifts.std(ddof=1):.3f} deg vs expected {spread:.3f} deg '
        f'over {seeds} seeds')


def test_bias_random_walk_std_grows_like_sqrt_t():
    k = 2e-3
    dt = 0.05
    n1, n2 = 10, 40            # t1 = 0.5 s, t2 = 2 s
    b1, b2 = [], []
    for seed in range(200):
        m = Mpu6050(Mpu6050Config(seed=seed, gyro_bias=(0.0, 0.0, 0.0), gyro_bias_random_walk=k,
                                  accel_noise_density=0.0, gyro_noise_density=0.0))
        for i in range(n2):
            m.sample(UPRIGHT, STILL, dt)
            if i + 1 == n1:
                b1.append(m.gyro_bias)
        b2.append(m.gyro_bias)
    b1, b2 = np.concatenate(b1), np.concatenate(b2)   # 600 draws each (200 seeds x 3 axes)
    t1, t2 = n1 * dt, n2 * dt
    tol = 4.0 / math.sqrt(2.0 * b1.size)
    for b, t in ((b1, t1), (b2, t2)):
        assert abs(b.std() / (k * math.sqrt(t)) - 1.0) < tol, (
            f'bias std {b.std():.3e} at t={t} s vs K sqrt(t) = {k * math.sqrt(t):.3e}')
    ratio = b2.std() / b1.std()
    assert abs(ratio / math.sqrt(t2 / t1) - 1.0) < 2 * tol, (
        f'std ratio {ratio:.3f} between t={t2} and t={t1}, sqrt(t2/t1) = {math.sqrt(t2 / t1)}')
    # increments are independent: std(b(t2) - b(t1)) = K sqrt(t2 - t1)
    inc = (b2 - b1).std()
    assert abs(inc / (k * math.sqrt(t2 - t1)) - 1.0) < tol, inc


@pytest.mark.parametrize('range_g,lsb_per_g', [(2, 16384), (4, 8192), (8, 4096), (16, 2048)])
def test_accel_quantisation_step_is_one_lsb_of_the_range(range_g, lsb_per_g):
    lsb = G0 / lsb_per_g
    m = Mpu6050(Mpu6050Config(accel_range_g=range_g, accel_noise_density=0.0,
                              gyro_noise_density=0.0, gyro_bias_random_walk=0.0))
    inputs = np.linspace(0.3, 0.3 + 7.3 * lsb, 400)
    out = np.array([m.sample((x, 0.0, G), STILL, DT).linear_acceleration[0] for x in inputs])
    steps = np.unique(np.round(np.diff(out) / lsb, 9))
    assert set(steps) == {0.0, 1.0}, f'steps {steps} LSB at +-{range_g} g'
    assert np.allclose(out / lsb, np.round(out / lsb), atol=1e-9)
    assert np.max(np.abs(out - inputs)) <= 0.5 * lsb * (1 + 1e-9)
    assert len(np.unique(out)) in (7, 8, 9)


@pytest.mark.parametrize('range_dps,lsb_per_dps', [(250, 131), (500, 65.5), (1000, 32.8),
                                                   (2000, 16.4)])
def test_gyro_quantisation_step_is_one_lsb_of_the_range(range_dps, lsb_per_dps):
    lsb = DEG / lsb_per_dps
    m = Mpu6050(Mpu6050Config(gyro_range_dps=range_dps, accel_noise_density=0.0,
                              gyro_noise_density=0.0, gyro_bias=(0, 0, 0),
                              gyro_bias_random_walk=0.0))
    inputs = np.linspace(-0.2, -0.2 + 5.5 * lsb, 300)
    out = np.array([m.sample(UPRIGHT, (0.0, x, 0.0), DT).angular_velocity[1] for x in inputs])
    steps = np.unique(np.round(np.diff(out) / lsb, 9))
    assert set(steps) == {0.0, 1.0}, f'steps {steps} LSB at +-{range_dps} deg/s'
    assert np.max(np.abs(out - inputs)) <= 0.5 * lsb * (1 + 1e-9)


def test_saturation_at_full_scale_flags_only_the_saturated_axes():
    m = Mpu6050(Mpu6050Config(accel_noise_density=0.0, gyro_noise_density=0.0,
                              gyro_bias=(0, 0, 0), gyro_bias_random_walk=0.0))
    s = m.sample((3.0 * G0, -2.5 * G0, G), (0.0, 20.0, -30.0), DT)   # 20 rad/s = 1146 deg/s
    assert s.linear_acceleration[0] == pytest.approx(32767 / 16384 * G0)   # +1.99994 g
    assert s.linear_acceleration[1] == pytest.approx(-2.0 * G0)            # -32768 LSB
    assert s.linear_acceleration[2] == pytest.approx(G, abs=G0 / 16384)
    assert s.accel_saturated.tolist() == [True, True, False]
    # 16-bit at 32.8 LSB/(deg/s): the register ends at 32767 / 32.8 = 999.0 deg/s
    assert s.angular_velocity[1] / DEG == pytest.approx(32767 / 32.8)
    assert s.angular_velocity[2] / DEG == pytest.approx(-32768 / 32.8)
    assert s.gyro_saturated.tolist() == [False, True, True]
    assert s.saturated
    inside = m.sample((1.9 * G0, 0.0, G), (0.0, 17.0, 0.0), DT)          # 974 deg/s
    assert not inside.saturated
    assert inside.linear_acceleration[0] == pytest.approx(1.9 * G0, abs=G0 / 16384)


def test_same_seed_same_output_other_seed_other_output_and_reset_replays():
    def sequence(model, n=300):
        return np.hstack(run(model, n))
    a = sequence(Mpu6050(Mpu6050Config(seed=42)))
    b = sequence(Mpu6050(Mpu6050Config(seed=42)))
    c = sequence(Mpu6050(Mpu6050Config(seed=43)))
    assert np.array_equal(a, b)
    assert np.mean(a != c) > 0.5, f'only {np.mean(a != c):.0%} of the values differ between seeds'
    m = Mpu6050(Mpu6050Config(seed=42))
    sequence(m, 123)
    m.reset()
    assert np.array_equal(sequence(m), a), 'after reset() the model must replay from the start'


def test_noise_streams_are_independent_of_the_other_figures():
    acc1, _ = run(Mpu6050(Mpu6050Config(seed=7)), 200)
    acc2, _ = run(Mpu6050(Mpu6050Config(seed=7, gyro_noise_density=1e-3,
                                        gyro_bias_random_walk=0.0)), 200)
    assert np.array_equal(acc1, acc2)


def test_random_constant_gyro_bias_is_drawn_from_the_seed():
    sigma = 0.01
    draws = np.array([Mpu6050(Mpu6050Config(seed=s, gyro_bias=(0, 0, 0), gyro_bias_sigma=sigma))
                      .gyro_bias for s in range(300)]).ravel()
    assert abs(draws.std() / sigma - 1.0) < 4.0 / math.sqrt(2 * draws.size), draws.std()
    assert abs(draws.mean()) < 4.0 * sigma / math.sqrt(draws.size), draws.mean()
    again = Mpu6050(Mpu6050Config(seed=4, gyro_bias=(0, 0, 0), gyro_bias_sigma=sigma)).gyro_bias
    assert np.array_equal(again, draws[12:15])


def test_rep145_variances_in_closed_form():
    cfg = Mpu6050Config()
    assert cfg.accel_variance(DT) == pytest.approx(0.039305 ** 2 + (G0 / 16384) ** 2 / 12,
                                                   rel=1e-4)
    assert cfg.gyro_variance(DT) == pytest.approx((0.05 * DEG) ** 2 + (DEG / 32.8) ** 2 / 12,
                                                  rel=1e-4)


@pytest.mark.parametrize('kwargs', [
    {'accel_range_g': 3}, {'gyro_range_dps': 1500}, {'seed': -1},
    {'accel_noise_density': float('nan')}, {'gyro_bias_random_walk': -1.0},
    {'gyro_bias': (0.0, 1.0)}, {'accel_bias': (0.0, float('inf'), 0.0)}])
def test_bad_configuration_is_refused_with_a_reason(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs)).split('_')[0]):
        Mpu6050Config(**kwargs)


def test_bad_samples_are_refused():
    m = Mpu6050()
    with pytest.raises(ValueError, match='specific_force'):
        m.sample((0.0, float('nan'), G), STILL, DT)
    with pytest.raises(ValueError, match='dt'):
        m.sample(UPRIGHT, STILL, 0.0)
