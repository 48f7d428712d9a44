"""MPU-6050 model: what the chip's registers say, in SI units, given the ideal motion.

Pure Python + numpy (no rclpy). The input is the ideal specific force ``f`` [m/s^2] (gravity
included: +g on z at rest upright) and angular velocity ``w`` [rad/s] at the mount point, in the
sensor frame, plus the sample interval ``dt`` [s]. The output is what a driver would compute from
the 16-bit registers, converted back to SI::

    a_raw = sat(round((f + b_a + n_a) / q_a))        n_a ~ N(0, sigma_a^2), per axis
    g_raw = sat(round((w + b_g(t) + n_g) / q_g))     n_g ~ N(0, sigma_g^2), per axis
    b_g(t_k) = b_g(t_{k-1}) + K_g sqrt(dt) xi_k      xi_k ~ N(0, 1)  (bias random walk)
    a = a_raw q_a,  g = g_raw q_g

with ``q`` the size of one LSB of the configured full-scale range and ``sat`` the clip to the
16-bit register range [-32768, 32767].

White noise is given as a density rho (per sqrt(Hz)); a sample taken at rate ``1/dt`` sees the
noise of the Nyquist band, ``sigma = rho * sqrt(1 / (2 dt))`` (the chip's low-pass filter set to
about half the read rate). See docs/sensors.md for where every default comes from.

Randomness: ``np.random.default_rng(seed)`` spawns one independent generator per process (accel
noise, gyro noise, gyro bias walk, initial-bias draw), so changing one noise figure never changes
the others' sequences. Each sample takes three standard normals from each of the first three;
they are drawn :data:`NOISE_BLOCK` samples ahead (one generator call per block instead of three
per sample: the same numbers in the same order). :meth:`Mpu6050.reset` restarts the model
exactly as constructed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

#: Standard gravity: the chip's "g" when converting LSB to m/s^2 and back [m/s^2].
STANDARD_GRAVITY = 9.80665
DEG = math.pi / 180.0

#: Accelerometer full-scale range [g] -> sensitivity [LSB/g] (datasheet, AFS_SEL 0..3).
ACCEL_SENSITIVITY = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}
#: Gyroscope full-scale range [deg/s] -> sensitivity [LSB/(deg/s)] (datasheet, FS_SEL 0..3).
GYRO_SENSITIVITY = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}
RAW_MIN = -32768
RAW_MAX = 32767

# --- where the defaults come from (docs/sensors.md) -------------------------------------------
#: The report's measured variance of the stationary accelerometer angle (section 3.4.6) [deg^2].
REPORT_PITCH_VARIANCE_DEG2 = 0.0527
#: The report's loop rate (the sample rate that variance was measured at) [Hz].
REPORT_SAMPLE_RATE = 200.0
#: Gravity of the simulated robot (robot.yaml), the az the variance above is relative to [m/s^2].
REPORT_GRAVITY = 9.81
#: Accelerometer noise density so that var(atan2(-ax, az)) = 0.0527 deg^2 at 200 Hz:
#: sigma_a = g * sqrt(0.0527) deg = 0.039305 m/s^2, rho = sigma_a / sqrt(200 Hz / 2)
#: (= 400.8 ug/sqrt(Hz); the datasheet says 400 ug/sqrt(Hz)) [m/s^2/sqrt(Hz)].
DEFAULT_ACCEL_NOISE_DENSITY = 3.9305e-3
#: Datasheet gyro rate noise density 0.005 deg/s/sqrt(Hz) [rad/s/sqrt(Hz)].
DEFAULT_GYRO_NOISE_DENSITY = 8.7266e-5
#: Constant gyro bias per axis [rad/s]: 0.05, 0.1, -0.03 deg/s. Pitch (y): 0.1 deg/s, i.e. the
#: integrated gyro angle at rest drifts 3 deg in 30 s (the report's Figure 3: a few degrees over
#: tens of seconds).
DEFAULT_GYRO_BIAS = (8.727e-4, 1.7453e-3, -5.236e-4)
#: Gyro bias random walk (rate random walk) [rad/s/sqrt(s)]: bias std grows 0.03 deg/s in 30 s
#: ("the size of the bias also increases over time", section 3.2).
DEFAULT_GYRO_BIAS_RANDOM_WALK = 1.0e-4

#: Samples of noise drawn at a time from each generator (``standard_normal((NOISE_BLOCK, 3))``
#: gives the numbers of ``NOISE_BLOCK`` calls of ``standard_normal(3)``, in order).
NOISE_BLOCK = 256


def _vector3(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f'{name} must have 3 elements (x, y, z), got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite, got {arr.tolist()}')
    return arr


@dataclasses.dataclass(frozen=True)
class Mpu6050Config:
    """Configuration of the model (SI units; see module docstring for the equations).

    Attributes
    ----------
    seed : int
        Seed of every random process (``np.random.default_rng(seed)``), >= 0.
    accel_range_g : int
        Accelerometer full scale, one of 2, 4, 8, 16 [g].
    gyro_range_dps : int
        Gyroscope full scale, one of 250, 500, 1000, 2000 [deg/s].
    accel_noise_density : float
        White noise density of each accelerometer axis [m/s^2/sqrt(Hz)], >= 0.
    gyro_noise_density : float
        White noise density of each gyro axis [rad/s/sqrt(Hz)], >= 0.
    accel_bias : 3 floats
        Constant accelerometer bias per axis [m/s^2].
    gyro_bias : 3 floats
        Constant part of the gyro bias per axis [rad/s].
    gyro_bias_sigma : float
        Std of an extra random constant gyro bias drawn per axis from the seed [rad/s], >= 0.
    gyro_bias_random_walk : float
        Gyro bias random walk density K_g [rad/s/sqrt(s)], >= 0.
    """

    seed: int = 0
    accel_range_g: int = 2
    gyro_range_dps: int = 1000
    accel_noise_density: float = DEFAULT_ACCEL_NOISE_DENSITY
    gyro_noise_density: float = DEFAULT_GYRO_NOISE_DENSITY
    accel_bias: Sequence[float] = (0.0, 0.0, 0.0)
    gyro_bias: Sequence[float] = DEFAULT_GYRO_BIAS
    gyro_bias_sigma: float = 0.0
    gyro_bias_random_walk: float = DEFAULT_GYRO_BIAS_RANDOM_WALK

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {self.seed!r}')
        if self.accel_range_g not in ACCEL_SENSITIVITY:
            raise ValueError(f'accel_range_g must be one of {sorted(ACCEL_SENSITIVITY)} g, '
                             f'got {self.accel_range_g!r}')
        if self.gyro_range_dps not in GYRO_SENSITIVITY:
            raise ValueError(f'gyro_range_dps must be one of {sorted(GYRO_SENSITIVITY)} deg/s, '
                             f'got {self.gyro_range_dps!r}')
        for name in ('accel_noise_density', 'gyro_noise_density', 'gyro_bias_sigma',
                     'gyro_bias_random_walk'):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
            object.__setattr__(self, name, value)
        object.__setattr__(self, 'seed', int(self.seed))
        object.__setattr__(self, 'accel_range_g', int(self.accel_range_g))
        object.__setattr__(self, 'gyro_range_dps', int(self.gyro_range_dps))
        object.__setattr__(self, 'accel_bias', tuple(_vector3(self.accel_bias, 'accel_bias')))
        object.__setattr__(self, 'gyro_bias', tuple(_vector3(self.gyro_bias, 'gyro_bias')))

    @property
    def accel_lsb(self) -> float:
        """One accelerometer LSB [m/s^2] (61.0 ug * g0 at +-2 g)."""
        return STANDARD_GRAVITY / ACCEL_SENSITIVITY[self.accel_range_g]

    @property
    def gyro_lsb(self) -> float:
        """One gyro LSB [rad/s] (1/32.8 deg/s at +-1000 deg/s)."""
        return DEG / GYRO_SENSITIVITY[self.gyro_range_dps]

    def accel_sigma(self, dt: float) -> float:
        """Per-sample accelerometer white noise std at sample interval ``dt`` [m/s^2]."""
        return self.accel_noise_density * math.sqrt(0.5 / dt)  # rho sqrt(fs / 2)

    def gyro_sigma(self, dt: float) -> float:
        """Per-sample gyro white noise std at sample interval ``dt`` [rad/s]."""
        return self.gyro_noise_density * math.sqrt(0.5 / dt)

    def accel_variance(self, dt: float) -> float:
        """REP-145 variance of each accelerometer axis: white noise + quantisation [m^2/s^4]."""
        return self.accel_sigma(dt) ** 2 + self.accel_lsb ** 2 / 12.0

    def gyro_variance(self, dt: float) -> float:
        """REP-145 variance of each gyro axis: white noise + quantisation [rad^2/s^2]."""
        return self.gyro_sigma(dt) ** 2 + self.gyro_lsb ** 2 / 12.0


class ImuSample:
    """One MPU-6050 reading in SI units.

    ``linear_acceleration`` [m/s^2] and ``angular_velocity`` [rad/s] are (3,) arrays (x, y, z of
    the sensor frame); ``accel_saturated`` / ``gyro_saturated`` are (3,) bool arrays, True where
    the register hit the end of its range; ``accel_raw`` / ``gyro_raw`` are the register values.
    The same values as plain Python numbers (the batch path's per-sample use, no array made):
    ``accel`` and ``gyro`` (3 floats each), ``saturated``. The arrays are made on first access.
    """

    __slots__ = ('accel', 'gyro', '_a_raw', '_g_raw', '_a_sat', '_g_sat', '_arrays')

    def __init__(self, linear_acceleration, angular_velocity, accel_raw, gyro_raw,
                 accel_saturated, gyro_saturated):
        self.accel = tuple(float(v) for v in linear_acceleration)
        self.gyro = tuple(float(v) for v in angular_velocity)
        self._a_raw = tuple(int(v) for v in accel_raw)
        self._g_raw = tuple(int(v) for v in gyro_raw)
        self._a_sat = tuple(bool(v) for v in accel_saturated)
        self._g_sat = tuple(bool(v) for v in gyro_saturated)
        self._arrays = None

    @classmethod
    def _of(cls, accel, gyro, a_raw, g_raw, a_sat, g_sat) -> 'ImuSample':
        """From tuples of the right types (the model's own, unchecked construction)."""
        s = cls.__new__(cls)
        s.accel, s.gyro, s._a_raw, s._g_raw, s._a_sat, s._g_sat = (
            accel, gyro, a_raw, g_raw, a_sat, g_sat)
        s._arrays = None
        return s

    def _array(self, i: int) -> np.ndarray:
        if self._arrays is None:
            self._arrays = (np.array(self.accel), np.array(self.gyro),
                            np.array(self._a_raw, dtype=np.int64),
                            np.array(self._g_raw, dtype=np.int64),
                            np.array(self._a_sat, dtype=bool), np.array(self._g_sat, dtype=bool))
        return self._arrays[i]

    linear_acceleration = property(lambda self: self._array(0))
    angular_velocity = property(lambda self: self._array(1))
    accel_raw = property(lambda self: self._array(2))
    gyro_raw = property(lambda self: self._array(3))
    accel_saturated = property(lambda self: self._array(4))
    gyro_saturated = property(lambda self: self._array(5))

    @property
    def saturated(self) -> bool:
        return any(self._a_sat) or any(self._g_sat)

    def __repr__(self) -> str:
        return (f'ImuSample(linear_acceleration={list(self.accel)}, '
                f'angular_velocity={list(self.gyro)}, saturated={self.saturated})')


def quantise(value: np.ndarray, lsb: float) -> tuple[np.ndarray, np.ndarray]:
    """16-bit register for ``value`` (SI) with LSB ``lsb``.

    Returns (raw int array, saturated bool array: True where the register is at a limit).
    :meth:`Mpu6050.sample` does the same per axis with floats (:func:`_register`).
    """
    counts = np.rint(np.asarray(value, dtype=float) / lsb)
    saturated = (counts <= RAW_MIN) | (counts >= RAW_MAX)
    raw = np.clip(counts, RAW_MIN, RAW_MAX).astype(np.int64)
    return raw, saturated


def _register(value: float, lsb: float) -> tuple[int, bool]:
    """:func:`quantise` of one float: ``(register, saturated)``, the same numbers (``round``
    rounds half to even as ``np.rint`` does)."""
    c = value / lsb
    if -40000.0 < c < 40000.0:
        r = round(c)
        if r <= RAW_MIN:
            return RAW_MIN, True
        if r >= RAW_MAX:
            return RAW_MAX, True
        return r, False
    return (RAW_MAX, True) if c > 0.0 else (RAW_MIN, True)   # far beyond, or infinite


_NOT_SATURATED = (False, False, False)


def _registers(x: float, y: float, z: float, lsb: float) -> tuple[tuple, tuple]:
    """:func:`_register` of three axes: ``((3 registers), (3 saturated flags))``."""
    cx, cy, cz = x / lsb, y / lsb, z / lsb
    if (-32766.0 < cx < 32766.0 and -32766.0 < cy < 32766.0
            and -32766.0 < cz < 32766.0):            # well inside: no register at a limit
        return (round(cx), round(cy), round(cz)), _NOT_SATURATED
    (rx, sx), (ry, sy), (rz, sz) = _register(x, lsb), _register(y, lsb), _register(z, lsb)
    return (rx, ry, rz), (sx, sy, sz)


def _floats3(value, name: str) -> tuple[float, float, float]:
    """``value`` as 3 finite floats (:func:`_vector3`'s rule, without an array for the usual
    3 plain numbers)."""
    try:
        if isinstance(value, np.ndarray):
            if value.shape != (3,):
                raise TypeError
            value = value.tolist()
        x, y, z = value
        x, y, z = float(x), float(y), float(z)
    except (TypeError, ValueError):
        x, y, z = _vector3(value, name).tolist()     # other shapes, or the reason it is bad
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f'{name} must be finite, got {[x, y, z]}')
    return x, y, z


class Mpu6050:
    """A seeded MPU-6050: call :meth:`sample` once per reading with the ideal motion and ``dt``.

    The configuration is read at construction and by :meth:`reset`.
    """

    def __init__(self, config: Mpu6050Config | None = None):
        self.config = config or Mpu6050Config()
        self.reset()

    def reset(self) -> None:
        """Back to the state right after construction (same seed, same sequences)."""
        cfg = self.config
        rng_accel, rng_gyro, rng_walk, rng_bias = np.random.default_rng(cfg.seed).spawn(4)
        self._draws = (rng_accel.standard_normal, rng_gyro.standard_normal,
                       rng_walk.standard_normal)
        self._noise: list = []    # per sample ahead: (accel, gyro, walk) standard normals, 3 each
        self._next = 0            # index in _noise of the next sample's
        self._accel_bias = tuple(float(v) for v in cfg.accel_bias)
        # b_g(0) = configured constant + an optional seeded random constant
        self._gyro_bias = (np.array(cfg.gyro_bias, dtype=float)
                           + cfg.gyro_bias_sigma * rng_bias.standard_normal(3)).tolist()
        self._lsb = (cfg.accel_lsb, cfg.gyro_lsb)
        self._dt = None           # the sample interval of the figures below
        self._scales = None       # (walk step, accel sigma, gyro sigma) at self._dt
        self.time = 0.0
        self.samples = 0

    def _draw_noise(self) -> list:
        """The standard normals of the next :data:`NOISE_BLOCK` samples: a list of
        ``((3 accel), (3 gyro), (3 walk))``, in the order the generators give them."""
        accel, gyro, walk = (draw((NOISE_BLOCK, 3)).tolist() for draw in self._draws)
        return list(zip(accel, gyro, walk))

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro bias now [rad/s] (3,): constant part plus random walk (a copy)."""
        return np.array(self._gyro_bias)

    @property
    def gyro_bias_y(self) -> float:
        """The pitch axis' gyro bias now [rad/s] (``gyro_bias[1]`` without an array)."""
        return self._gyro_bias[1]

    @property
    def accel_bias(self) -> np.ndarray:
        """The accelerometer bias [m/s^2] (3,) (a copy)."""
        return np.array(self._accel_bias)

    def sample(self, specific_force, angular_velocity, dt: float) -> ImuSample:
        """One reading.

        Parameters
        ----------
        specific_force : array_like, shape (3,)
            Ideal specific force at the mount point, sensor frame [m/s^2] (+g on z at rest).
        angular_velocity : array_like, shape (3,)
            Ideal angular velocity, sensor frame [rad/s].
        dt : float
            Time since the previous reading [s], > 0: scales the white noise (Nyquist band) and
            the random walk step.

        Returns
        -------
        ImuSample
        """
        fx, fy, fz = _floats3(specific_force, 'specific_force')
        wx, wy, wz = _floats3(angular_velocity, 'angular_velocity')
        dt = float(dt)
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f'dt must be finite and > 0 s, got {dt!r}')
        if dt != self._dt:
            cfg = self.config
            self._scales = (cfg.gyro_bias_random_walk * math.sqrt(dt), cfg.accel_sigma(dt),
                            cfg.gyro_sigma(dt))
            self._dt = dt
        k_walk, s_a, s_g = self._scales
        # Every generator is drawn from at every sample, whatever the figures, so that the
        # sequences depend only on the seed and the number of samples. Plain floats from here
        # on: the same IEEE operations, in the same order, as on (3,) arrays.
        noise, i = self._noise, self._next
        if i == len(noise):
            noise = self._noise = self._draw_noise()
            i = 0
        self._next = i + 1
        (xa0, xa1, xa2), (xg0, xg1, xg2), (xb0, xb1, xb2) = noise[i]
        b = self._gyro_bias
        b = self._gyro_bias = [b[0] + k_walk * xb0, b[1] + k_walk * xb1, b[2] + k_walk * xb2]
        ba = self._accel_bias
        lsb_a, lsb_g = self._lsb
        a_raw, a_sat = _registers(fx + ba[0] + s_a * xa0, fy + ba[1] + s_a * xa1,
                                  fz + ba[2] + s_a * xa2, lsb_a)          # f + b_a + n_a
        g_raw, g_sat = _registers(wx + b[0] + s_g * xg0, wy + b[1] + s_g * xg1,
                                  wz + b[2] + s_g * xg2, lsb_g)           # w + b_g + n_g
        self.time += dt
        self.samples += 1
        return ImuSample._of((a_raw[0] * lsb_a, a_raw[1] * lsb_a, a_raw[2] * lsb_a),
                             (g_raw[0] * lsb_g, g_raw[1] * lsb_g, g_raw[2] * lsb_g),
                             a_raw, g_raw, a_sat, g_sat)


def accel_pitch(linear_acceleration):
    """Accelerometer pitch angle atan2(-ax, az) [rad] (positive = top leaning forward, +x).

    ``linear_acceleration`` has shape (3,) (returns a float) or (N, 3) (returns an (N,) array).
    """
    a = np.asarray(linear_acceleration, dtype=float)
    pitch = np.arctan2(-a[..., 0], a[..., 2])
    return float(pitch) if pitch.ndim == 0 else pitch
