"""config/imu.yaml (the installed defaults) equals the parameter tables of both nodes, and
the tables' defaults are the models' own defaults."""

import dataclasses
import os

from bb_common.parameters import yaml_problems
from bb_imu import encoder_node, imu_node
from bb_imu.encoder import EncoderConfig
from bb_imu.mpu6050 import Mpu6050Config

CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config', 'imu.yaml')


def test_imu_section_equals_the_table():
    assert yaml_problems(CONFIG, 'imu', imu_node.PARAMS) == []


def test_encoders_section_equals_the_table():
    assert yaml_problems(CONFIG, 'encoders', encoder_node.PARAMS) == []


def test_the_tables_declare_the_models_defaults():
    for table, config in ((imu_node.PARAMS, Mpu6050Config()),
                          (encoder_node.PARAMS, EncoderConfig())):
        for f in dataclasses.fields(config):
            value = getattr(config, f.name)
            assert table[f.name].default == (list(value) if isinstance(value, tuple) else value)
    assert imu_node.PARAMS['frame_id'].default == imu_node.FRAME_ID


def test_the_models_rules_are_the_tables_cross_check():
    good = imu_node.PARAMS.defaults()
    assert imu_node.PARAMS.problem(good) is None
    assert 'gyro_range_dps must be one of' in imu_node.PARAMS.problem(
        {**good, 'gyro_range_dps': 1500})
    assert '3 elements' in imu_node.PARAMS.problem({**good, 'gyro_bias': [0.0, 0.1]})
    assert 'reverse_edge_offset' in encoder_node.PARAMS.problem(
        {**encoder_node.PARAMS.defaults(), 'reverse_edge_offset': 1.0})
