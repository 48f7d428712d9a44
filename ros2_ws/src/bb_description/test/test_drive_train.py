"""The drive train's figures and its duty -> voltage rule (bb_description.drive_train)."""

import math

import pytest

from bb_description.drive_train import (
    IDEAL_DRIVE, REPORT_DRIVE, DriveTrain, motor_voltage)


def test_motor_voltage_clips_quantises_and_has_a_dead_zone():
    assert motor_voltage(0.5, 12.0) == 6.0
    assert motor_voltage(3.0, 12.0) == 12.0 and motor_voltage(-3.0, 12.0) == -12.0
    assert motor_voltage(0.03, 12.0, dead_zone=10 / 255) == 0.0
    assert motor_voltage(-0.04, 12.0, dead_zone=10 / 255) == pytest.approx(-0.48)
    # 8-bit PWM: the nearest k / 255
    assert motor_voltage(0.1, 12.0, pwm_levels=255) == pytest.approx(round(25.5) / 255 * 12.0)


def test_drive_train_figures():
    assert IDEAL_DRIVE.ideal and not REPORT_DRIVE.ideal
    assert REPORT_DRIVE.dead_zone == pytest.approx(10 / 255) and REPORT_DRIVE.backlash == 0.05
    assert REPORT_DRIVE.voltage(0.02, 12.0) == 0.0
    for bad in (dict(dead_zone=1.0), dict(dead_zone=-0.1), dict(backlash=-1e-3),
                dict(backlash=math.nan), dict(dead_zone=True)):
        with pytest.raises(ValueError):
            DriveTrain(**bad)
