"""The estimator and controller run where the simulator is not installed (a real robot).

Each node is started with ``pybullet`` and ``bb_sim`` made unimportable (tests/no_pybullet) and
must answer over DDS: an estimator turns /imu/data_raw samples into /tilt, a controller turns
/imu/data and /joint_states into /wheel_pwm.
"""

import math
import os

import pytest
from builtin_interfaces.msg import Time
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray

from bb_bringup import graph_testing as bbt

BLOCKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'no_pybullet')
PERIOD_NS = 5_000_000


def _env(ros_env):
    env = dict(ros_env)
    env['PYTHONPATH'] = BLOCKER + os.pathsep + env.get('PYTHONPATH', '')
    return env


def test_the_blocker_blocks(ros_env):
    import subprocess
    import sys
    out = subprocess.run([sys.executable, '-c', 'import pybullet'], env=_env(ros_env),
                         capture_output=True, text=True)
    assert out.returncode != 0 and 'not installed on this robot' in out.stderr, out.stderr


def _stamp(t_ns):
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


@pytest.mark.parametrize('exe', ['kalman_node', 'complementary_node', 'model_kalman_node'])
def test_estimator_answers_without_pybullet(exe, ros_env, test_node):
    node, executor = test_node
    raw = node.create_publisher(Imu, '/imu/data_raw', qos_profile_sensor_data)
    tilts = []
    node.create_subscription(Float64, '/tilt', lambda m: tilts.append(m.data),
                             qos_profile_sensor_data)
    with bbt.start_node('bb_kalman', exe, _env(ros_env)) as proc:
        bbt.wait_for(lambda: node.count_subscribers('/imu/data_raw') >= 1, 20.0, executor,
                     processes=[proc], describe=lambda: proc.output()[-2000:])
        t_ns = [1_000_000_000]
        tilt = 0.1

        def send():   # a still body at 0.1 rad: gravity seen by the accelerometer
            m = Imu()
            m.header.stamp = _stamp(t_ns[0])
            m.header.frame_id = 'imu_link'
            m.orientation_covariance[0] = -1.0
            m.linear_acceleration.x = -9.81 * math.sin(tilt)
            m.linear_acceleration.z = 9.81 * math.cos(tilt)
            raw.publish(m)
            t_ns[0] += PERIOD_NS
            return bool(tilts)

        bbt.wait_for(send, 30.0, executor, period=0.005, processes=[proc],
                     describe=lambda: proc.output()[-2000:])
        assert 'pybullet' not in proc.output()
    assert tilts[-1] == pytest.approx(tilt, abs=0.02)


@pytest.mark.parametrize('exe', ['lqr_node', 'pid_node'])
def test_controller_answers_without_pybullet(exe, ros_env, test_node):
    node, executor = test_node
    reliable1 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE)
    imu = node.create_publisher(Imu, '/imu/data', qos_profile_sensor_data)
    js = node.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
    duties = []
    node.create_subscription(Float64MultiArray, '/wheel_pwm',
                             lambda m: duties.append(list(m.data)), reliable1)
    with bbt.start_node('bb_control', exe, _env(ros_env)) as proc:
        bbt.wait_for(lambda: node.count_subscribers('/imu/data') >= 1
                     and node.count_subscribers('/joint_states') >= 1, 20.0, executor,
                     processes=[proc], describe=lambda: proc.output()[-2000:])
        t_ns = [1_000_000_000]

        def send():   # upright and still: the controller answers every estimate
            j = JointState()
            j.header.stamp = _stamp(t_ns[0])
            j.name = ['left_wheel_joint', 'right_wheel_joint']
            j.position, j.velocity = [0.0, 0.0], [0.0, 0.0]
            js.publish(j)
            m = Imu()
            m.header.stamp = _stamp(t_ns[0])
            m.orientation.w = 1.0
            imu.publish(m)
            t_ns[0] += PERIOD_NS
            return len(duties) >= 5

        bbt.wait_for(send, 30.0, executor, period=0.005, processes=[proc],
                     describe=lambda: proc.output()[-2000:])
    assert all(len(d) == 2 and all(math.isfinite(v) for v in d) for d in duties), duties
