"""bb_common.fresh: the factory's messages are the generated constructor's, field by field."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from bb_common.fresh import factory

TYPES = (Imu, JointState, Float64MultiArray, Float64, DiagnosticArray, Clock)


def fields(msg):
    """Every field, recursively, as (name, type, value) (arrays as lists)."""
    out = []
    for slot in type(msg).__slots__:
        value = getattr(msg, slot)
        if hasattr(type(value), '_fields_and_field_types'):
            out.append((slot, type(value), fields(value)))
        else:
            out.append((slot, type(value), list(value) if hasattr(value, '__len__') and
                        not isinstance(value, str) else value))
    return out


@pytest.mark.parametrize('cls', TYPES)
def test_a_new_message_is_the_constructors(cls):
    made = factory(cls)()
    assert type(made) is cls and made == cls() and fields(made) == fields(cls())
    # (not the serialised bytes themselves: CDR's alignment padding is not initialised)
    assert deserialize_message(serialize_message(made), cls) == cls()


def test_messages_share_nothing_mutable_with_each_other_or_the_template():
    new = factory(Imu)
    a, b = new(), new()
    a.header.stamp.sec = 5
    a.header.frame_id = 'x'
    a.orientation.w = 0.5
    a.orientation_covariance[0] = -1.0
    a.angular_velocity.y = 2.0
    assert b == Imu() and new() == Imu() and a != b
    assert deserialize_message(serialize_message(a), Imu) == a
    new_js, new_cmd = factory(JointState), factory(Float64MultiArray)
    js = new_js()
    js.name.append('left_wheel_joint')
    js.position.append(1.0)
    assert new_js() == JointState()
    cmd = new_cmd()
    cmd.layout.dim.append(MultiArrayDimension(label='me'))
    assert new_cmd().layout.dim == []
