"""config/controller.yaml holds exactly the code defaults of the node."""

import os

import pytest
import yaml

from bb_control import controller_node

HERE = os.path.dirname(os.path.abspath(__file__))


def flatten(d, prefix=''):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def test_yaml_equals_code_defaults():
    with open(os.path.join(HERE, '..', 'config', 'controller.yaml'), encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    params = flatten(doc['balance_controller']['ros__parameters'])
    assert set(params) == set(controller_node.DEFAULTS), (
        sorted(set(params) ^ set(controller_node.DEFAULTS)))
    for name, value in controller_node.DEFAULTS.items():
        assert params[name] == pytest.approx(value), (name, params[name], value)
    assert 'mode' not in params   # chosen by the executable


def test_wheel_mean():
    from sensor_msgs.msg import JointState
    import math
    m = JointState(name=['right_wheel_joint', 'left_wheel_joint'], position=[1.0, 3.0],
                   velocity=[-2.0, 4.0])
    assert controller_node.wheel_mean(m) == (2.0, 1.0)
    assert all(math.isnan(v) for v in controller_node.wheel_mean(JointState(name=['a'])))
