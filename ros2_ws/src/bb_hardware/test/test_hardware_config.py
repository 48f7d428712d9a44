"""config/hardware.yaml equals the nodes' declared defaults (types included)."""

import os

import rclpy
import yaml
from rclpy.context import Context

from bb_hardware.encoder_gpio_node import EncoderGpioNode
from bb_hardware.motor_driver_node import MotorDriverNode
from bb_hardware.mpu6050_node import Mpu6050Node

CONFIG = os.path.join(os.path.dirname(os.path.dirname(__file__)), 'config', 'hardware.yaml')


def declared_defaults(node_class, name):
    """Declare the node's parameters on a bare node (no device opened) and read them."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node(name, context=ctx)
        try:
            return node_class._declare_parameters(node)
        finally:
            node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_config_equals_code_defaults():
    with open(CONFIG, encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    for cls, name in ((Mpu6050Node, 'imu'), (MotorDriverNode, 'motor_driver'),
                      (EncoderGpioNode, 'encoders')):
        defaults = declared_defaults(cls, name)
        for key, value in doc[name]['ros__parameters'].items():
            assert key in defaults, f'{name}: {key} is not a parameter'
            got = defaults[key]
            got = list(got) if isinstance(got, (list, tuple)) or hasattr(got, 'tolist') else got
            assert got == value and type(got) is type(value), (name, key, got, value)
