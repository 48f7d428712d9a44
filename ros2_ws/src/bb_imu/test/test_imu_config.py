"""config/imu.yaml (the installed defaults) equals the code defaults of both nodes."""

import dataclasses
import os

import pytest
import yaml

from bb_imu.encoder import EncoderConfig
from bb_imu.imu_node import FRAME_ID
from bb_imu.mpu6050 import Mpu6050Config

CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config', 'imu.yaml')


def load():
    with open(CONFIG, encoding='utf-8') as f:
        return yaml.safe_load(f)


def as_plain(value):
    return list(value) if isinstance(value, tuple) else value


def test_imu_section_equals_the_code_defaults():
    params = load()['imu']['ros__parameters']
    code = {f.name: as_plain(getattr(Mpu6050Config(), f.name))
            for f in dataclasses.fields(Mpu6050Config)}
    code['frame_id'] = FRAME_ID
    assert params == code


def test_encoders_section_equals_the_code_defaults():
    params = load()['encoders']['ros__parameters']
    code = {f.name: getattr(EncoderConfig(), f.name) for f in dataclasses.fields(EncoderConfig)}
    assert params == code


@pytest.mark.parametrize('section', ['imu', 'encoders'])
def test_types_match(section):
    # ROS parameter types come from the yaml: an int default must stay an int, a double a double.
    params = load()[section]['ros__parameters']
    cfg = Mpu6050Config() if section == 'imu' else EncoderConfig()
    for name, value in params.items():
        if name == 'frame_id':
            continue
        expected = getattr(cfg, name)
        if isinstance(expected, tuple):
            assert all(isinstance(v, float) for v in value), (name, value)
        else:
            assert type(value) is type(expected), (name, value, expected)
