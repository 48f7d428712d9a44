"""bb_common's conversions against closed forms."""

import math
from types import SimpleNamespace

import pytest

from bb_common.quaternion import (NO_ESTIMATE, has_orientation, imu_pitch, pitch_from_quaternion,
                                  pitch_from_xyzw, quaternion_from_pitch)
from bb_common.stamps import NS_PER_S, clock_ns, sec_nanosec, stamp_ns, to_stamp


def test_stamp_round_trip_is_exact():
    for ns in (0, 1, NS_PER_S - 1, NS_PER_S, 123 * NS_PER_S + 456_789_012, 2 ** 62):
        msg = to_stamp(ns)
        assert (msg.sec, msg.nanosec) == sec_nanosec(ns)
        assert stamp_ns(msg) == ns
    assert stamp_ns(SimpleNamespace(sec=2, nanosec=5)) == 2_000_000_005


def test_to_stamp_fills_a_given_message():
    from builtin_interfaces.msg import Time
    t = Time()
    assert to_stamp(3_000_000_007, t) is t and (t.sec, t.nanosec) == (3, 7)


def test_clock_ns_is_the_clocks_now_in_nanoseconds():
    from rclpy.clock import ROSClock
    from rclpy.time import Time
    clock = ROSClock()
    clock._set_ros_time_is_active(True)
    for ns in (0, 1, 5 * NS_PER_S + 7, 2 ** 62):
        clock.set_ros_time_override(Time(nanoseconds=ns))
        assert clock_ns(clock) == clock.now().nanoseconds == ns
    clock._set_ros_time_is_active(False)          # the system time: between two now()s
    before = clock.now().nanoseconds
    assert before <= clock_ns(clock) <= clock.now().nanoseconds


@pytest.mark.parametrize('theta', [0.0, 0.3, -0.3, 1.2, -1.5])
def test_pitch_of_a_pitch_rotation_is_the_angle(theta):
    x, y, z, w = quaternion_from_pitch(theta)
    assert (x, z) == (0.0, 0.0) and x * x + y * y + z * z + w * w == pytest.approx(1.0)
    assert (y, w) == (math.sin(theta / 2), math.cos(theta / 2))
    assert pitch_from_xyzw(x, y, z, w) == pytest.approx(theta, abs=1e-12)
    assert pitch_from_quaternion(SimpleNamespace(x=x, y=y, z=z, w=w)) == pitch_from_xyzw(x, y, z, w)


def test_pitch_of_a_yawed_quaternion_and_of_nan():
    # yaw 90 deg then pitch 0.2: ZYX pitch is still 0.2
    cy, sy = math.cos(math.pi / 4), math.sin(math.pi / 4)
    cp, sp = math.cos(0.1), math.sin(0.1)
    q = (-sy * sp, cy * sp, sy * cp, cy * cp)     # q_yaw * q_pitch, (x, y, z, w)
    assert pitch_from_xyzw(*q) == pytest.approx(0.2)
    assert math.isnan(pitch_from_xyzw(0.0, math.nan, 0.0, 1.0))
    assert pitch_from_xyzw(0.0, 1.0, 0.0, 1.0) == pytest.approx(math.pi / 2)   # clamped


def test_an_imu_message_marked_no_estimate_has_no_pitch():
    from sensor_msgs.msg import Imu
    m = Imu()
    m.orientation.y, m.orientation.w = math.sin(0.05), math.cos(0.05)
    assert has_orientation(m) and imu_pitch(m) == pitch_from_quaternion(m.orientation)
    assert imu_pitch(m) == pytest.approx(0.1, abs=1e-12)
    m.orientation_covariance[0] = NO_ESTIMATE          # REP-145: no orientation
    assert not has_orientation(m) and imu_pitch(m) is None


def test_readiness_message_round_trip():
    from bb_common.readiness import Readiness, from_message, to_message
    for state in (Readiness(True, 3_145_000_000, 'estimating'),
                  Readiness(False, 0, 'calibrating: 50 still samples')):
        msg = to_message('/tilt_estimator', state)
        assert msg.status[0].name == '/tilt_estimator'
        assert msg.status[0].values[0].value == str(state.ready).lower()
        assert from_message(msg) == state
