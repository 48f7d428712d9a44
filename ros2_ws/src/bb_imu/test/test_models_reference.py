"""The MPU-6050 and encoder models (plain floats per sample) against their former numpy forms.

The models compute each sample with Python floats and ints (issue 17: the batch path's
per-sample cost). The numpy formulations they replaced are kept here as the independent
reference: the same seeds must give the same numbers, bit for bit (same generator calls in
the same order, the same IEEE operations), including register ties (half an LSB, which both
round to even), saturation and uneven sample intervals.
"""

import collections
import math

import numpy as np
import pytest

from bb_imu.encoder import EncoderConfig, EncoderModel, WindowedSpeed
from bb_imu.mpu6050 import RAW_MAX, RAW_MIN, Mpu6050, Mpu6050Config


class NumpyMpu6050:
    """The model as it was written with (3,) arrays (git ec0c36d)."""

    def __init__(self, cfg: Mpu6050Config):
        self.cfg = cfg
        rng_accel, rng_gyro, rng_walk, rng_bias = np.random.default_rng(cfg.seed).spawn(4)
        self.rngs = rng_accel, rng_gyro, rng_walk
        self.accel_bias = np.array(cfg.accel_bias, dtype=float)
        self.gyro_bias = (np.array(cfg.gyro_bias, dtype=float)
                          + cfg.gyro_bias_sigma * rng_bias.standard_normal(3))

    @staticmethod
    def quantise(value, lsb):
        counts = np.rint(np.asarray(value, dtype=float) / lsb)
        saturated = (counts <= RAW_MIN) | (counts >= RAW_MAX)
        return np.clip(counts, RAW_MIN, RAW_MAX).astype(np.int64), saturated

    def sample(self, f, w, dt):
        cfg = self.cfg
        f, w = np.asarray(f, dtype=float), np.asarray(w, dtype=float)
        xi_a, xi_g, xi_b = (r.standard_normal(3) for r in self.rngs)
        self.gyro_bias = self.gyro_bias + cfg.gyro_bias_random_walk * math.sqrt(dt) * xi_b
        a_true = f + self.accel_bias + cfg.accel_sigma(dt) * xi_a
        g_true = w + self.gyro_bias + cfg.gyro_sigma(dt) * xi_g
        a_raw, a_sat = self.quantise(a_true, cfg.accel_lsb)
        g_raw, g_sat = self.quantise(g_true, cfg.gyro_lsb)
        return a_raw * cfg.accel_lsb, g_raw * cfg.gyro_lsb, a_raw, g_raw, a_sat, g_sat


@pytest.mark.parametrize('kwargs', [
    {},
    {'seed': 7, 'accel_range_g': 16, 'gyro_range_dps': 250, 'gyro_bias_sigma': 0.02,
     'gyro_bias_random_walk': 1e-2, 'accel_bias': (0.1, -0.2, 0.05)},
    {'seed': 3, 'accel_noise_density': 0.0, 'gyro_noise_density': 0.0,
     'gyro_bias': (0.0, 0.0, 0.0), 'gyro_bias_random_walk': 0.0},
])
def test_mpu6050_gives_the_numpy_formulas_numbers_bit_for_bit(kwargs):
    cfg = Mpu6050Config(**kwargs)
    model, ref = Mpu6050(cfg), NumpyMpu6050(cfg)
    rng = np.random.default_rng(11)
    lsb_a, lsb_g = cfg.accel_lsb, cfg.gyro_lsb
    for k in range(600):
        dt = 0.005 if k % 7 else float(rng.uniform(0.001, 0.02))      # uneven intervals too
        f = rng.normal(0.0, 3.0 * 9.81, 3)                               # beyond +-2 g often
        w = rng.normal(0.0, 10.0, 3)                                     # beyond 250 deg/s often
        if k % 5 == 0:     # exactly on register ties (n + 1/2 LSB) when the noise is off
            f = (rng.integers(-500, 500, 3) + 0.5) * lsb_a
            w = (rng.integers(-500, 500, 3) + 0.5) * lsb_g
        inputs = (f.tolist(), w.tolist()) if k % 2 else (f, w)           # arrays and lists
        s = model.sample(*inputs, dt)
        a, g, a_raw, g_raw, a_sat, g_sat = ref.sample(f, w, dt)
        assert np.array_equal(s.linear_acceleration, a), k
        assert np.array_equal(s.angular_velocity, g), k
        assert s.accel == tuple(a.tolist()) and s.gyro == tuple(g.tolist()), k
        assert s.accel_raw.dtype == np.int64 and np.array_equal(s.accel_raw, a_raw), k
        assert np.array_equal(s.gyro_raw, g_raw), k
        assert np.array_equal(s.accel_saturated, a_sat), k
        assert np.array_equal(s.gyro_saturated, g_sat), k
        assert s.saturated == bool(a_sat.any() or g_sat.any()), k
        assert np.array_equal(model.gyro_bias, ref.gyro_bias), k
        assert model.gyro_bias_y == ref.gyro_bias[1]
    assert model.samples == 600


def test_mpu6050_far_beyond_the_range_saturates_like_the_clip():
    cfg = Mpu6050Config(accel_noise_density=0.0, gyro_noise_density=0.0)
    s = Mpu6050(cfg).sample((1e300, -1e300, 9.81), (1e6, -1e6, 0.0), 0.005)
    a, _, a_raw, g_raw, _, _ = NumpyMpu6050(cfg).sample((1e300, -1e300, 9.81),
                                                        (1e6, -1e6, 0.0), 0.005)
    assert np.array_equal(s.accel_raw, a_raw) and np.array_equal(s.gyro_raw, g_raw)
    assert s.accel_saturated.tolist() == [True, True, False]
    assert s.gyro_saturated.tolist() == [True, True, False]


def test_mpu6050_accepts_the_shapes_it_did_and_refuses_with_the_same_reasons():
    cfg = Mpu6050Config(seed=2)
    a = Mpu6050(cfg).sample(np.array([[0.0], [0.1], [9.81]]), [0, 0, 0], 0.005)
    b = Mpu6050(cfg).sample((0.0, 0.1, 9.81), (0.0, 0.0, 0.0), 0.005)
    assert a.accel == b.accel and a.gyro == b.gyro
    m = Mpu6050()
    for bad, match in (((0.0, 9.81), 'specific_force must have 3'),
                       ((0.0, math.inf, 9.81), 'specific_force must be finite'),
                       ('abc', None)):
        with pytest.raises(ValueError, match=match):
            m.sample(bad, (0.0, 0.0, 0.0), 0.005)
    with pytest.raises(ValueError, match='dt'):
        m.sample((0.0, 0.0, 9.81), (0.0, 0.0, 0.0), -0.005)
    fresh = Mpu6050().sample((0.0, 0.0, 9.81), (0.0, 0.0, 0.0), 0.005)
    after = m.sample((0.0, 0.0, 9.81), (0.0, 0.0, 0.0), 0.005)
    assert after.accel == fresh.accel and after.gyro == fresh.gyro, \
        'a refused sample must draw nothing from the noise streams'


class NumpyEncoder:
    """The encoder model as it was written with arrays (git ec0c36d)."""

    def __init__(self, cfg: EncoderConfig):
        self.cfg, self.counts, self.u, self.time = cfg, None, None, 0.0
        self.history = collections.deque(maxlen=cfg.speed_window + 1)

    def update(self, angles, dt):
        u = np.asarray(angles, dtype=float) / self.cfg.tick
        if self.counts is None:
            self.counts = np.floor(u).astype(np.int64)
        else:
            d = self.cfg.reverse_edge_offset
            up = np.floor(u) - np.floor(self.u)
            down = np.floor(self.u - d) - np.floor(u - d)
            self.counts = self.counts + np.where(u > self.u, up, -down).astype(np.int64)
            self.time += float(dt)
        self.u = u
        self.history.append((self.time, self.counts))
        t0, c0 = self.history[0]
        elapsed = self.time - t0
        speed = ((self.counts - c0) * self.cfg.tick / elapsed if elapsed > 0.0
                 else np.zeros(self.counts.shape))
        return self.counts * self.cfg.tick, speed


@pytest.mark.parametrize('cfg', [EncoderConfig(),
                                 EncoderConfig(counts_per_rev=2248, reverse_edge_offset=0.0,
                                               speed_window=3)])
@pytest.mark.parametrize('n', [1, 2, 3])
def test_encoder_gives_the_numpy_formulas_numbers_bit_for_bit(cfg, n):
    model, ref = EncoderModel(cfg, n=n), NumpyEncoder(cfg)
    rng = np.random.default_rng(n)
    angles = np.cumsum(rng.normal(0.0, 2.0 * cfg.tick, (800, n)), axis=0)
    angles[::9] = np.round(angles[::9] / cfg.tick * 2.0) / 2.0 * cfg.tick   # on the edges
    for k, a in enumerate(angles):
        dt = None if k == 0 else (0.005 if k % 5 else float(rng.uniform(0.001, 0.01)))
        inputs = a.tolist() if k % 2 else a
        pos, vel = model.update(inputs, dt)
        rpos, rvel = ref.update(a, dt)
        assert np.array_equal(pos, rpos) and np.array_equal(vel, rvel), k
        assert np.array_equal(model.counts, ref.counts) and model.counts.dtype == np.int64
    # read() is the same rule with floats out
    other = EncoderModel(cfg, n=n)
    for k, a in enumerate(angles[:50]):
        p, v = other.read(tuple(a.tolist()), None if k == 0 else 0.005)
        assert all(type(x) is float for x in (*p, *v))


def test_windowed_speed_update_and_speeds_agree():
    a, b = WindowedSpeed(3, 0.01), WindowedSpeed(3, 0.01)
    for k, counts in enumerate(([0, 0], [1, -2], [5, -3], [9, 1], [12, 4])):
        arr = a.update(k * 0.005, np.array(counts))
        assert arr.dtype == float and arr.tolist() == b.speeds(k * 0.005, counts)
