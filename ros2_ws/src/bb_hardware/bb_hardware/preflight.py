"""The pre-flight check of a real robot, before any node starts (pure Python: no rclpy).

:func:`preflight` checks, in this order, and refuses with a message naming what is wrong:

1. ``i2c``: the I2C bus opens (``/dev/i2c-N``) and the device at the address answers
   WHO_AM_I = 0x68 (an MPU-6050);
2. ``pins``: every motor and encoder pin can be claimed (gpiozero: not in use by another
   process or twice in the configuration, and present on the board); released again at once;
3. ``still``: the robot is still, as the estimator's calibration needs (the gyro bias is what a
   still gyro reads): the chip is configured as the node configures it and ``still_time`` s of
   samples are read; the robot moves if the spread (standard deviation) of any gyro axis
   exceeds ``gyro_std_limit`` or of any accelerometer axis ``accel_std_limit``. A still
   MPU-6050 reads about 0.05 deg/s and 0.04 m/s^2 of noise at 200 Hz; a hand holding the
   robot several deg/s.

The still check needs the chip, so it is skipped (and says so) when the I2C check failed. The
devices are the real ones by default (``smbus2``, gpiozero's default pin factory); tests give
the emulated MPU-6050 bus and gpiozero's mock pins.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from bb_hardware.gpio import EncoderPins, MotorPins
from bb_hardware.mpu6050_driver import DeviceError, Mpu6050Driver, describe, open_bus
from bb_hardware.mpu6050_registers import DEFAULT_ADDRESS, DEFAULT_BUS, ChipConfig

#: Defaults (equal to config/hardware.yaml's, which robot.py reads).
STILL_TIME = 1.0              # s of samples for the still check
GYRO_STD_LIMIT = 0.0087       # rad/s (0.5 deg/s) per axis
ACCEL_STD_LIMIT = 0.3         # m/s^2 per axis
MIN_STILL_SAMPLES = 20


class PreflightError(RuntimeError):
    """The robot may not start: ``problems`` lists every check that refused."""

    def __init__(self, problems: list[str]):
        super().__init__('pre-flight check failed: ' + '; '.join(problems))
        self.problems = list(problems)


@dataclasses.dataclass
class PreflightConfig:
    """What to check (the hardware nodes' parameters; BCM pin numbers)."""
    i2c_bus: int = DEFAULT_BUS
    i2c_address: int = DEFAULT_ADDRESS
    chip: ChipConfig = dataclasses.field(default_factory=ChipConfig)
    motor_pins: dict = dataclasses.field(
        default_factory=lambda: {'left': (17, 27, 12), 'right': (23, 24, 13)})
    encoder_pins: dict = dataclasses.field(
        default_factory=lambda: {'left': (5, 6), 'right': (16, 26)})
    pwm_frequency: float = 1000.0
    encoder_pull: str = 'up'
    still_time: float = STILL_TIME
    gyro_std_limit: float = GYRO_STD_LIMIT
    accel_std_limit: float = ACCEL_STD_LIMIT


@dataclasses.dataclass
class Check:
    name: str          # i2c, pins, still
    ok: bool | None    # None: not made (an earlier check failed)
    message: str


@dataclasses.dataclass
class PreflightReport:
    checks: list

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def problems(self) -> list[str]:
        return [c.message for c in self.checks if c.ok is False]

    def lines(self) -> list[str]:
        mark = {True: 'ok     ', False: 'REFUSED', None: 'skipped'}
        return [f'  {mark[c.ok]} {c.name:<5} {c.message}' for c in self.checks]


def check_i2c(cfg: PreflightConfig, bus_opener=open_bus):
    """(Check, driver or None): the bus opens and WHO_AM_I is an MPU-6050's."""
    try:
        bus = bus_opener(cfg.i2c_bus)
    except DeviceError as exc:
        return Check('i2c', False, str(exc)), None
    except OSError as exc:
        return Check('i2c', False, f'cannot open I2C bus {cfg.i2c_bus} '
                                   f'(/dev/i2c-{cfg.i2c_bus}): {exc}'), None
    chip = dataclasses.replace(cfg.chip, address=int(cfg.i2c_address))
    driver = Mpu6050Driver(bus, chip, bus_number=cfg.i2c_bus)
    try:
        who = driver.probe()
    except DeviceError as exc:
        _close(bus)
        return Check('i2c', False, str(exc)), None
    return Check('i2c', True, f'MPU-6050 on {describe(cfg.i2c_bus, cfg.i2c_address)} '
                              f'(WHO_AM_I 0x{who:02X})'), driver


def check_pins(cfg: PreflightConfig, factory=None) -> Check:
    """Every motor and encoder pin claimed once, then released."""
    opened, problems = [], []
    try:
        for side, pins in cfg.motor_pins.items():
            try:
                opened.append(MotorPins(side, pins, cfg.pwm_frequency, factory))
            except DeviceError as exc:
                problems.append(str(exc))
        for side, pins in cfg.encoder_pins.items():
            try:
                opened.append(EncoderPins(side, pins, lambda channel, level: None,
                                          cfg.encoder_pull, factory))
            except DeviceError as exc:
                problems.append(str(exc))
    finally:
        for dev in opened:
            dev.close()
    if problems:
        return Check('pins', False, '; '.join(problems))
    every = [p for pins in (*cfg.motor_pins.values(), *cfg.encoder_pins.values()) for p in pins]
    return Check('pins', True, f'GPIO {", ".join(map(str, every))} available')


def check_still(cfg: PreflightConfig, driver: Mpu6050Driver, sleep=time.sleep) -> Check:
    """Configure the chip as the node does, read ``still_time`` s of samples, judge."""
    try:
        driver.configure()
    except DeviceError as exc:
        return Check('still', False, str(exc))
    period = 1.0 / float(cfg.chip.sample_rate)
    wanted = max(MIN_STILL_SAMPLES, int(round(cfg.still_time / period)))
    gyro, accel = [], []
    for _ in range(wanted):
        sleep(period)
        reading = driver.read()
        if reading is not None:
            gyro.append(reading.angular_velocity)
            accel.append(reading.linear_acceleration)
    if len(gyro) < MIN_STILL_SAMPLES:
        return Check('still', False, f'only {len(gyro)} of {wanted} reads of '
                                     f'{driver.where} succeeded '
                                     f'({driver.counters.i2c_errors} I2C errors)')
    gyro_std = np.std(np.asarray(gyro), axis=0)
    accel_std = np.std(np.asarray(accel), axis=0)
    figures = (f'gyro std {np.degrees(gyro_std.max()):.2f} deg/s (limit '
               f'{np.degrees(cfg.gyro_std_limit):.2f}), accel std {accel_std.max():.3f} m/s^2 '
               f'(limit {cfg.accel_std_limit:g}) over {len(gyro)} samples')
    if gyro_std.max() > cfg.gyro_std_limit or accel_std.max() > cfg.accel_std_limit:
        return Check('still', False, f'the robot is moving: {figures}; hold it still (upright '
                                     f'on its stand) for the calibration and start again')
    return Check('still', True, f'still: {figures}')


def preflight(cfg: PreflightConfig | None = None, *, bus_opener=open_bus, pin_factory=None,
              sleep=time.sleep) -> PreflightReport:
    """Every check of the module docstring; the report says which refused and why."""
    cfg = cfg or PreflightConfig()
    i2c, driver = check_i2c(cfg, bus_opener)
    checks = [i2c, check_pins(cfg, pin_factory)]
    if driver is None:
        checks.append(Check('still', None, 'needs the MPU-6050 (the I2C check failed)'))
    else:
        try:
            checks.append(check_still(cfg, driver, sleep))
        finally:
            _close(driver.bus)
    return PreflightReport(checks)


def _close(bus) -> None:
    close = getattr(bus, 'close', None)
    if close is not None:
        try:
            close()
        except OSError:
            pass
