"""config/hardware.yaml equals the drivers' parameter tables (types included)."""

import os

import pytest

from bb_common.parameters import yaml_problems
from bb_hardware import encoder_gpio_node, motor_driver_node, mpu6050_node

CONFIG = os.path.join(os.path.dirname(os.path.dirname(__file__)), 'config', 'hardware.yaml')
TABLES = {'imu': mpu6050_node.PARAMS, 'motor_driver': motor_driver_node.PARAMS,
          'encoders': encoder_gpio_node.PARAMS}


@pytest.mark.parametrize('node', sorted(TABLES))
def test_config_equals_the_table(node):
    assert yaml_problems(CONFIG, node, TABLES[node]) == []


@pytest.mark.parametrize('node', sorted(TABLES))
def test_a_driver_is_configured_at_start_only(node):
    assert all(p.read_only for p in TABLES[node])


def test_the_tables_refuse_what_the_drivers_cannot_run():
    imu = mpu6050_node.PARAMS
    assert imu.problem(imu.defaults()) is None
    assert 'device must be one of i2c, emulated' in imu.problem({**imu.defaults(), 'device': 'x'})
    assert imu.problem({**imu.defaults(), 'axes': ['x', 'x', 'z']}) is not None   # ChipConfig
    motors = motor_driver_node.PARAMS
    assert 'left_pins must be 3 integers' in motors.problem({**motors.defaults(),
                                                             'left_pins': [1, 2]})
    enc = encoder_gpio_node.PARAMS
    assert 'decoding must be one of' in enc.problem({**enc.defaults(), 'decoding': 'x2'})
    assert 'joint_names must be 2 strings' in enc.problem({**enc.defaults(),
                                                           'joint_names': ['a']})
