"""The real robot's pre-flight check against the emulated MPU-6050 and gpiozero's mock pins."""

import math

import numpy as np
import pytest

from bb_hardware.emulated_mpu6050 import EmulatedMpu6050Bus
from bb_hardware.gpio import make_factory
from bb_hardware.mpu6050_driver import DeviceError
from bb_hardware.preflight import PreflightConfig, preflight

G = 9.80665


class MovingChip(EmulatedMpu6050Bus):
    """The emulated chip takes a sample before every burst read: the robot at rest, or rocked
    by a hand (``rock`` rad/s amplitude about the axle at 2 Hz)."""

    def __init__(self, rock: float = 0.0, **kw):
        super().__init__(**kw)
        self.rock = rock
        self.k = 0

    def read_i2c_block_data(self, address, register, length, force=None):
        t = self.k * 0.005
        self.k += 1
        rate = self.rock * math.sin(2 * math.pi * 2.0 * t)
        self.load([0.0, 0.0, G], [0.0, rate, 0.0], 0.005)
        return super().read_i2c_block_data(address, register, length, force)


def opener(chip):
    return lambda bus_number: chip


def no_bus(bus_number):
    raise DeviceError(f'cannot open I2C bus {bus_number} (/dev/i2c-{bus_number}): '
                      f'[Errno 2] No such file or directory')


def run(chip=None, factory=None, bus_opener=None, **cfg):
    factory = factory or make_factory('mock')
    return preflight(PreflightConfig(**cfg), bus_opener=bus_opener or opener(chip or MovingChip()),
                     pin_factory=factory, sleep=lambda s: None)


def test_a_still_robot_with_free_pins_passes():
    report = run()
    assert report.ok, report.lines()
    assert [c.name for c in report.checks] == ['i2c', 'pins', 'still']
    assert 'WHO_AM_I 0x68' in report.checks[0].message
    assert 'GPIO 17, 27, 12, 23, 24, 13, 5, 6, 16, 26 available' in report.checks[1].message


def test_the_pins_are_released_after_the_check():
    factory = make_factory('mock')
    assert run(factory=factory).ok
    assert run(factory=factory).ok   # a second check (or the nodes) can claim them again


def test_a_missing_bus_is_refused_naming_it():
    report = run(bus_opener=no_bus, i2c_bus=3)
    assert not report.ok
    assert report.checks[0].ok is False and '/dev/i2c-3' in report.checks[0].message
    assert report.checks[2].ok is None   # the still check needs the chip


def test_no_device_at_the_address_is_refused_naming_it():
    report = run(i2c_address=0x69)
    assert not report.ok and '0x69' in report.problems[0] and 'no device answers' in \
        report.problems[0]


def test_a_wrong_who_am_i_is_refused():
    chip = MovingChip()
    chip.regs[0x75] = 0x70   # an MPU-6500's WHO_AM_I
    report = run(chip)
    assert not report.ok
    assert report.problems == ['the device on I2C bus 1 (/dev/i2c-1), address 0x68 is not an '
                               'MPU-6050: WHO_AM_I (0x75) = 0x70, expected 0x68']


def test_a_busy_pin_is_refused_naming_it():
    from gpiozero import DigitalOutputDevice
    factory = make_factory('mock')
    holder = DigitalOutputDevice(24, pin_factory=factory)   # someone else holds GPIO 24
    try:
        report = run(factory=factory)
    finally:
        holder.close()
    assert not report.ok and report.checks[1].ok is False
    assert 'GPIO 24 (right motor direction B)' in report.checks[1].message
    assert report.checks[0].ok and report.checks[2].ok   # the others still checked


def test_a_pin_configured_twice_is_refused():
    report = run(encoder_pins={'left': (5, 6), 'right': (16, 5)})
    assert not report.ok and 'GPIO 5 (right encoder B)' in report.checks[1].message


def test_a_moving_robot_is_refused():
    report = run(MovingChip(rock=0.5))
    assert not report.ok and report.checks[2].ok is False
    assert 'the robot is moving' in report.checks[2].message
    assert 'hold it still' in report.checks[2].message


def test_the_still_limit_sits_between_chip_noise_and_a_hand():
    # The emulated chip's noise (bb_imu's MPU-6050 model) passes; a slow sway of 0.05 rad/s
    # (2.9 deg/s peak) is refused.
    assert run(MovingChip(rock=0.0)).ok
    assert not run(MovingChip(rock=0.05)).ok


def test_a_chip_that_stops_answering_during_the_still_check_is_refused():
    chip = MovingChip(fail_after=5)
    report = run(chip)
    assert not report.ok and 'only 5 of 200 reads' in report.checks[2].message


@pytest.mark.parametrize('every', [7])
def test_intermittent_i2c_errors_are_retried_not_refused(every):
    assert run(MovingChip(fail_every=every)).ok


def test_the_config_matches_the_shipped_node_defaults():
    import os

    import yaml
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, '..', 'config', 'hardware.yaml')) as f:
        doc = yaml.safe_load(f)
    cfg = PreflightConfig()
    assert cfg.i2c_bus == doc['imu']['ros__parameters']['i2c_bus']
    assert cfg.i2c_address == doc['imu']['ros__parameters']['i2c_address']
    for side in ('left', 'right'):
        assert list(cfg.motor_pins[side]) == doc['motor_driver']['ros__parameters'][
            f'{side}_pins']
        assert list(cfg.encoder_pins[side]) == doc['encoders']['ros__parameters'][
            f'{side}_pins']
    assert np.isclose(cfg.pwm_frequency, doc['motor_driver']['ros__parameters']['pwm_frequency'])
