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
