"""H-bridge channel logic and the /wheel_pwm command check."""

import math

import pytest

from bb_common.wheel_command import wheel_command_error
from bb_hardware.hbridge import OFF, ChannelOutput, channel_output, output_duty


def test_duty_to_pins_direction_and_pwm():
    assert channel_output(0.3) == ChannelOutput(1, 0, 0.3)
    assert channel_output(-0.3) == ChannelOutput(0, 1, 0.3)
    assert channel_output(0.0) == OFF
    assert channel_output(1.0) == ChannelOutput(1, 0, 1.0)
    assert channel_output(0.3, invert=True) == ChannelOutput(0, 1, 0.3)
    for d in (-1.0, -0.5, 0.0, 0.25, 1.0):
        for inv in (False, True):
            assert output_duty(channel_output(d, invert=inv), invert=inv) == d


def test_dead_zone_offset_as_the_sketch_adds_it_but_zero_stays_zero():
    assert channel_output(0.2, offset=0.05).pwm == pytest.approx(0.25)
    assert channel_output(-0.2, offset=0.05) == ChannelOutput(0, 1, pytest.approx(0.25))
    assert channel_output(0.99, offset=0.05).pwm == 1.0
    assert channel_output(0.0, offset=0.05) == OFF


@pytest.mark.parametrize('bad', [[0.1], [0.1, 0.2, 0.3], [math.nan, 0.0], [0.0, math.inf],
                                 [1.01, 0.0], [0.0, -1.5], []])
def test_bad_commands_are_named(bad):
    assert wheel_command_error(bad)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf, 1.01, -1.5])
def test_a_channel_refuses_a_duty_it_cannot_drive(bad):
    with pytest.raises(ValueError, match='duty'):
        channel_output(bad)


def test_good_commands_pass():
    assert wheel_command_error([1.0, -1.0]) is None
    assert wheel_command_error((0.0, 0.5)) is None


def test_mock_motor_pins_drive_the_duty_and_keep_no_history():
    from bb_hardware.gpio import MotorPins, make_factory
    pins = MotorPins('left', (17, 27, 12), 1000.0, make_factory('mock'))
    try:
        for k in range(2000):      # 10 s of commands at 200 Hz, both directions
            duty = 0.4 * math.sin(0.01 * k)
            pins.set(channel_output(duty))
            assert output_duty(pins.read()) == pytest.approx(duty, abs=1e-12)
            pins.forget_history()
        held = [len(d.pin.states) for d in (pins.dir_a, pins.dir_b, pins.pwm)]
        assert max(held) <= 1, held
    finally:
        pins.close()
