"""The /wheel_pwm arbitration rule of the sim (bb_sim.sim_node.command_source_error)."""

from bb_sim.sim_node import command_source_error

SOURCE = 'balance_controller'


def test_only_the_command_source_drives_when_others_publish():
    assert command_source_error(SOURCE, SOURCE, 3) is None
    assert 'not by the command_source' in command_source_error('intruder', SOURCE, 1)
    assert 'unlabelled' in command_source_error('', SOURCE, 2)


def test_an_unlabelled_sole_publisher_or_no_source_is_taken():
    assert command_source_error('', SOURCE, 1) is None      # a bridge, a test: nothing to arbitrate
    assert command_source_error('', SOURCE, 0) is None      # not discovered yet
    assert command_source_error('anyone', '', 5) is None     # arbitration off


def test_dangerous_settings_are_named():
    from bb_sim.sim_node import danger
    assert danger('motor_dead_zone', 0.3, 200.0, None) is None
    assert 'cannot make small corrections' in danger('motor_dead_zone', 0.99, 200.0, None)
    assert danger('rate_factor', 1.0, 200.0, 50.0) is None        # real time is always taken
    assert danger('rate_factor', 1000.0, 200.0, None) is None     # nothing measured yet
    assert danger('rate_factor', 1.2, 200.0, 2.0) is None          # 4.2 ms per sample, 2 ms answers
    assert 'holds at most x2.00' in danger('rate_factor', 1000.0, 200.0, 2.0)
