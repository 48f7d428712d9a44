"""MPU-6050 register map, configuration writes and sample conversion (pure Python).

Everything the driver needs to know about the chip, with no I/O: which bytes to write where,
and how the 14 bytes of a burst read at ACCEL_XOUT_H become SI values in ``imu_link``.

Burst read (datasheet register map rev 4.2, registers 59-72)::

    0x3B ACCEL_XOUT_H .. 0x40 ACCEL_ZOUT_L   3 x int16, big-endian, two's complement
    0x41 TEMP_OUT_H, 0x42 TEMP_OUT_L          int16, T = raw / 340 + 36.53 deg C
    0x43 GYRO_XOUT_H .. 0x48 GYRO_ZOUT_L      3 x int16

    a = raw * g0 / S_a   (S_a = 16384, 8192, 4096, 2048 LSB/g for +-2, 4, 8, 16 g)
    w = raw * pi/180 / S_g  (S_g = 131, 65.5, 32.8, 16.4 LSB/(deg/s) for +-250 .. 2000 deg/s)

The sensitivities and g0 are bb_imu.mpu6050's (the simulated chip's), so a register value means
the same here and there. A register at -32768 or 32767 is at full scale (saturated).

Axis mapping: ``axes`` names, for each of imu_link's x, y, z (REP-103: x forward, y left,
z up), the chip axis that points that way, with a sign: ``('x', 'y', 'z')`` for a chip mounted
with its X forward and Z up; ``('-y', 'x', 'z')`` for the report's board (chip X along the
axle, pointing left; the sketch takes the tilt rate from gyro X, see docs/hardware.md).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import struct

import numpy as np

from bb_imu.mpu6050 import (ACCEL_SENSITIVITY, DEG, GYRO_SENSITIVITY, RAW_MAX, RAW_MIN,
                            STANDARD_GRAVITY)

DEFAULT_ADDRESS = 0x68     # AD0 low (0x69 with AD0 high)
DEFAULT_BUS = 1            # /dev/i2c-1: the Raspberry Pi's GPIO 2/3 header bus

# -- registers ----------------------------------------------------------------------------
SMPLRT_DIV = 0x19
CONFIG = 0x1A
GYRO_CONFIG = 0x1B
ACCEL_CONFIG = 0x1C
INT_STATUS = 0x3A
ACCEL_XOUT_H = 0x3B
TEMP_OUT_H = 0x41
GYRO_XOUT_H = 0x43
PWR_MGMT_1 = 0x6B
PWR_MGMT_2 = 0x6C
WHO_AM_I = 0x75
WHO_AM_I_VALUE = 0x68      # bits 6:1 of the 7-bit address, whatever AD0 is
BURST_LENGTH = 14          # ACCEL_XOUT_H .. GYRO_ZOUT_L

GYRO_OUTPUT_RATE_DLPF = 1000.0   # Hz: gyro output rate with the DLPF on (8 kHz with it off)
#: CONFIG.DLPF_CFG -> (accelerometer, gyroscope) bandwidth [Hz] (datasheet table, register 26)
DLPF_BANDWIDTH = {0: (260, 256), 1: (184, 188), 2: (94, 98), 3: (44, 42), 4: (21, 20),
                  5: (10, 10), 6: (5, 5)}
#: DLPF 2: 94/98 Hz, about the Nyquist band of a 200 Hz read (the band the IMU model assumes)
DEFAULT_DLPF = 2
#: FS_SEL / AFS_SEL (bits 4:3) of each range
GYRO_FS_SEL = {250: 0, 500: 1, 1000: 2, 2000: 3}
ACCEL_AFS_SEL = {2: 0, 4: 1, 8: 2, 16: 3}
#: PWR_MGMT_1 = 0x01: SLEEP = 0 (awake), CLKSEL = 1 (PLL on the X gyro, the datasheet's advice
#: over the internal 8 MHz oscillator that 0x00 selects)
PWR_MGMT_1_RUN = 0x01
#: The LQR sketch's gyro divisor (32768 / 1000) [LSB/(deg/s)]
SKETCH_GYRO_SENSITIVITY = 32.768
#: The sketch's write meant for CONFIG went to this *device* address (register 0x00, value 0x00)
SKETCH_CONFIG_DEVICE = 0x1A

PROFILES = ('intended', 'report_sketch')
AXES = ('x', 'y', 'z')


def temperature_c(raw: int) -> float:
    """TEMP_OUT [LSB] -> deg C (datasheet: raw / 340 + 36.53)."""
    return raw / 340.0 + 36.53


def temperature_raw(celsius: float) -> int:
    """deg C -> TEMP_OUT [LSB] (inverse of :func:`temperature_c`, clipped to int16)."""
    return int(min(RAW_MAX, max(RAW_MIN, round((celsius - 36.53) * 340.0))))


@dataclasses.dataclass(frozen=True)
class Write:
    """One register write: ``value`` to ``register`` of the device at ``address``."""
    address: int
    register: int
    value: int
    what: str


@dataclasses.dataclass(frozen=True)
class ChipConfig:
    """The chip's configuration and how its registers are read.

    Attributes
    ----------
    accel_range_g, gyro_range_dps : int
        Full scales (bb_imu.mpu6050's ranges). The intended configuration: +-2 g, +-1000 deg/s.
    sample_rate : float
        Output data rate [Hz] the sample-rate divider is set for (the node's read rate):
        1 kHz / (1 + SMPLRT_DIV), so 1000 / sample_rate must be an integer.
    dlpf : int
        CONFIG.DLPF_CFG, 0..6 (2: 94/98 Hz).
    profile : str
        ``intended`` (the values above) or ``report_sketch``: the report's MPUsetup() byte for byte
        (SMPLRT_DIV 0; CONFIG written to device 0x1A instead; PWR_MGMT_1 0x00; PWR_MGMT_2 0x00;
        GYRO_CONFIG 0x02, i.e. FS_SEL 0 = +-250 deg/s; ACCEL_CONFIG 0x00) and its LQR sketch's
        scaling (gyro / 32.768, accel / 16384): every rate 4.0 times too large.
    axes : 3 str
        For imu_link x, y, z: the chip axis ('x', '-y', ...) pointing that way.
    address : int
        7-bit I2C address of the chip.
    """

    accel_range_g: int = 2
    gyro_range_dps: int = 1000
    sample_rate: float = 200.0
    dlpf: int = DEFAULT_DLPF
    profile: str = 'intended'
    axes: tuple = AXES
    address: int = DEFAULT_ADDRESS

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f'register profile must be one of {PROFILES}, got {self.profile!r}')
        if self.accel_range_g not in ACCEL_SENSITIVITY:
            raise ValueError(f'accel_range_g must be one of {sorted(ACCEL_SENSITIVITY)}, '
                             f'got {self.accel_range_g!r}')
        if self.gyro_range_dps not in GYRO_SENSITIVITY:
            raise ValueError(f'gyro_range_dps must be one of {sorted(GYRO_SENSITIVITY)}, '
                             f'got {self.gyro_range_dps!r}')
        if self.dlpf not in DLPF_BANDWIDTH:
            raise ValueError(f'dlpf must be one of {sorted(DLPF_BANDWIDTH)}, got {self.dlpf!r}')
        rate = float(self.sample_rate)
        divider = GYRO_OUTPUT_RATE_DLPF / rate if math.isfinite(rate) and rate > 0 else 0.0
        if not (1.0 <= divider <= 256.0 and abs(divider - round(divider)) < 1e-9):
            raise ValueError(f'sample_rate must be 1000 Hz / n for n in 1..256 (the chip\'s '
                             f'sample-rate divider with the DLPF on), got {self.sample_rate!r}')
        if not 0x03 <= int(self.address) <= 0x77:
            raise ValueError(f'i2c_address must be a 7-bit address 0x03..0x77, '
                             f'got {self.address!r}')
        object.__setattr__(self, 'axes', tuple(axis_map(self.axes)[2]))

    # -- what the registers mean -------------------------------------------------------------
    @property
    def effective_gyro_range_dps(self) -> int:
        """The range the chip is really in (the sketch's GYRO_CONFIG 0x02 leaves FS_SEL 0)."""
        return 250 if self.profile == 'report_sketch' else self.gyro_range_dps

    @property
    def effective_accel_range_g(self) -> int:
        return 2 if self.profile == 'report_sketch' else self.accel_range_g

    @property
    def accel_lsb(self) -> float:
        """m/s^2 per LSB the driver converts with."""
        return STANDARD_GRAVITY / ACCEL_SENSITIVITY[self.effective_accel_range_g]

    @property
    def gyro_lsb(self) -> float:
        """rad/s per LSB the driver converts with (the sketch: 1/32.768 deg/s, its slip)."""
        if self.profile == 'report_sketch':
            return DEG / SKETCH_GYRO_SENSITIVITY
        return DEG / GYRO_SENSITIVITY[self.gyro_range_dps]

    @property
    def smplrt_div(self) -> int:
        return int(round(GYRO_OUTPUT_RATE_DLPF / float(self.sample_rate))) - 1

    def writes(self) -> list[Write]:
        """The configuration writes, in order (wake first)."""
        a = int(self.address)
        if self.profile == 'report_sketch':   # MPUsetup(), Appendices 2 and 4, byte for byte
            return [
                Write(a, SMPLRT_DIV, 0x00, 'SMPLRT_DIV 0 (commented "1000 Hz"; 8 kHz, DLPF off)'),
                Write(SKETCH_CONFIG_DEVICE, 0x00, 0x00,
                      'meant for CONFIG (0x1A) but sent to device 0x1A: the DLPF stays off'),
                Write(a, PWR_MGMT_1, 0x00, 'PWR_MGMT_1 0x00: awake, internal 8 MHz clock'),
                Write(a, PWR_MGMT_2, 0x00, 'PWR_MGMT_2 0x00: all axes on'),
                Write(a, GYRO_CONFIG, 0x02, 'GYRO_CONFIG 0x02 (commented "+-1000 deg/s"; '
                                            'FS_SEL 0: +-250 deg/s)'),
                Write(a, ACCEL_CONFIG, 0x00, 'ACCEL_CONFIG 0x00: +-2 g'),
            ]
        return [
            Write(a, PWR_MGMT_1, PWR_MGMT_1_RUN, 'PWR_MGMT_1 0x01: wake (SLEEP 0), PLL X gyro'),
            Write(a, PWR_MGMT_2, 0x00, 'PWR_MGMT_2 0x00: all axes on'),
            Write(a, SMPLRT_DIV, self.smplrt_div,
                  f'SMPLRT_DIV {self.smplrt_div}: 1 kHz / {self.smplrt_div + 1} = '
                  f'{self.sample_rate:g} Hz'),
            Write(a, CONFIG, self.dlpf, f'CONFIG 0x{self.dlpf:02X}: DLPF '
                  f'{DLPF_BANDWIDTH[self.dlpf][0]}/{DLPF_BANDWIDTH[self.dlpf][1]} Hz, no FSYNC'),
            Write(a, GYRO_CONFIG, GYRO_FS_SEL[self.gyro_range_dps] << 3,
                  f'GYRO_CONFIG 0x{GYRO_FS_SEL[self.gyro_range_dps] << 3:02X}: '
                  f'+-{self.gyro_range_dps} deg/s'),
            Write(a, ACCEL_CONFIG, ACCEL_AFS_SEL[self.accel_range_g] << 3,
                  f'ACCEL_CONFIG 0x{ACCEL_AFS_SEL[self.accel_range_g] << 3:02X}: '
                  f'+-{self.accel_range_g} g'),
        ]


def range_from_registers(gyro_config: int, accel_config: int) -> tuple[int, int]:
    """(accel range g, gyro range deg/s) that GYRO_CONFIG / ACCEL_CONFIG bytes select."""
    fs = (gyro_config >> 3) & 0x3
    afs = (accel_config >> 3) & 0x3
    gyro = {v: k for k, v in GYRO_FS_SEL.items()}[fs]
    accel = {v: k for k, v in ACCEL_AFS_SEL.items()}[afs]
    return accel, gyro


def axis_map(axes) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Parse ``axes`` (see module docstring) -> (index (3,), sign (3,), normalised names).

    ``link[i] = sign[i] * chip[index[i]]``. Refuses anything but a signed permutation of x, y,
    z forming a right-handed frame. Parsed once per distinct ``axes`` (it runs for every sample:
    uncached it was half the emulated chip's CPU per sample); the arrays are read-only.
    """
    index, sign, norm = _axis_map(tuple(str(a) for a in axes))
    return index, sign, list(norm)


@functools.lru_cache(maxsize=64)
def _axis_map(axes: tuple) -> tuple[np.ndarray, np.ndarray, tuple]:
    names = [a.strip().lower() for a in axes]
    if len(names) != 3:
        raise ValueError(f'axes must name 3 chip axes (for imu_link x, y, z), got {list(axes)}')
    index, sign = [], []
    for n in names:
        s = -1.0 if n.startswith('-') else 1.0
        bare = n.lstrip('+-')
        if bare not in AXES:
            raise ValueError(f'axes: {n!r} is not one of x, y, z, -x, -y, -z')
        index.append(AXES.index(bare))
        sign.append(s)
    if sorted(index) != [0, 1, 2]:
        raise ValueError(f'axes must use each chip axis once, got {names}')
    m = np.zeros((3, 3))
    for i, (j, s) in enumerate(zip(index, sign)):
        m[i, j] = s
    if np.linalg.det(m) < 0:
        raise ValueError(f'axes {names} form a left-handed frame (a mirror, not a mounting)')
    norm = [('-' if s < 0 else '') + AXES[j] for j, s in zip(index, sign)]
    index, sign = np.array(index), np.array(sign)
    index.flags.writeable = sign.flags.writeable = False
    return index, sign, tuple(norm)


def chip_to_link(vector, axes) -> np.ndarray:
    """A chip-frame vector (3,) in imu_link."""
    index, sign, _ = axis_map(axes)
    v = np.asarray(vector)
    return sign * v[index]


def link_to_chip(vector, axes) -> np.ndarray:
    """An imu_link vector (3,) in the chip frame (inverse of :func:`chip_to_link`)."""
    index, sign, _ = axis_map(axes)
    v = np.asarray(vector)
    out = np.zeros(3, dtype=v.dtype)
    out[index] = sign * v
    return out


@dataclasses.dataclass
class RawFrame:
    """The registers of one burst read: int16 counts in the chip frame."""
    accel: np.ndarray        # (3,) int
    temperature: int
    gyro: np.ndarray         # (3,) int

    @property
    def accel_saturated(self) -> np.ndarray:
        return (self.accel <= RAW_MIN) | (self.accel >= RAW_MAX)

    @property
    def gyro_saturated(self) -> np.ndarray:
        return (self.gyro <= RAW_MIN) | (self.gyro >= RAW_MAX)


def decode_burst(data) -> RawFrame:
    """14 bytes from ACCEL_XOUT_H -> :class:`RawFrame` (big-endian int16s)."""
    data = bytes(bytearray(data))
    if len(data) != BURST_LENGTH:
        raise ValueError(f'a burst read is {BURST_LENGTH} bytes, got {len(data)}')
    ax, ay, az, t, gx, gy, gz = struct.unpack('>7h', data)
    return RawFrame(np.array([ax, ay, az]), t, np.array([gx, gy, gz]))


def encode_burst(frame: RawFrame) -> bytes:
    """:class:`RawFrame` -> the 14 register bytes (what the chip holds; emulation and tests)."""
    values = [*map(int, frame.accel), int(frame.temperature), *map(int, frame.gyro)]
    return struct.pack('>7h', *values)


@dataclasses.dataclass
class Reading:
    """One converted sample in imu_link: SI values, saturation flags, temperature."""
    linear_acceleration: np.ndarray   # (3,) m/s^2
    angular_velocity: np.ndarray      # (3,) rad/s
    temperature: float                # deg C
    accel_saturated: np.ndarray       # (3,) bool, imu_link axes
    gyro_saturated: np.ndarray

    @property
    def saturated(self) -> bool:
        return bool(self.accel_saturated.any() or self.gyro_saturated.any())


def convert(frame: RawFrame, config: ChipConfig) -> Reading:
    """Registers -> SI in imu_link with the configuration's scale and axis mapping."""
    axes = config.axes
    return Reading(
        linear_acceleration=chip_to_link(frame.accel * config.accel_lsb, axes),
        angular_velocity=chip_to_link(frame.gyro * config.gyro_lsb, axes),
        temperature=temperature_c(frame.temperature),
        accel_saturated=_flags_to_link(frame.accel_saturated, axes),
        gyro_saturated=_flags_to_link(frame.gyro_saturated, axes))


def _flags_to_link(flags, axes) -> np.ndarray:
    index, _, _ = axis_map(axes)
    return np.asarray(flags, dtype=bool)[index]
