"""Node test of ``imu`` over real DDS: /sim/imu in, /imu/data_raw out.

The test plays the simulator: it publishes ideal samples one at a time and waits for each
answer, then checks the answers against the pure model run here with the same seed and inputs
(bit for bit), and the REP-145 fields (frame, stamps, covariances, no orientation)."""

import math

import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from bb_common.testing import set_parameter, start_node, wait_for
from bb_imu.mpu6050 import Mpu6050, Mpu6050Config

G = 9.81
STEP_NS = 5_000_000          # 200 Hz
SEED = 7


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def sim_imu(t_ns, f, w):
    msg = Imu()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.header.frame_id = 'imu_link'
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = f
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = w
    return msg


def motion(k):
    """Ideal IMU signals of a slowly rocking body (tilt 0.05 sin, rate its derivative)."""
    theta = 0.05 * math.sin(0.3 * k)
    rate = 0.05 * 0.3 / (STEP_NS * 1e-9) * math.cos(0.3 * k)
    return (-G * math.sin(theta), 0.0, G * math.cos(theta)), (0.0, rate, 0.0)


@pytest.fixture
def imu_graph(ros_env, test_node):
    node, executor = test_node
    received = []
    sub = node.create_subscription(Imu, '/imu/data_raw', received.append, qos_profile_sensor_data)
    pub = node.create_publisher(Imu, '/sim/imu', qos_profile_sensor_data)
    with start_node('bb_imu', 'imu_node', ros_env, params={'seed': SEED}) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1,
                 20.0, executor, processes=[proc],
                 describe=lambda: 'imu node not discovered')
        yield node, executor, pub, received, proc


def test_imu_node_output_is_the_model_with_rep145_fields(imu_graph):
    node, executor, pub, received, proc = imu_graph
    model = Mpu6050(Mpu6050Config(seed=SEED))

    def exchange(t_ns, f, w):
        before = len(received)
        pub.publish(sim_imu(t_ns, f, w))
        wait_for(lambda: len(received) > before, 5.0, executor, processes=[proc],
                 describe=lambda: f'no /imu/data_raw for stamp {t_ns} ns')
        assert len(received) == before + 1
        return received[-1]

    def expect(msg, t_ns, f, w, dt):
        s = model.sample(f, w, dt)
        assert stamp_ns(msg.header.stamp) == t_ns
        got_a = [msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z]
        got_w = [msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z]
        assert got_a == s.linear_acceleration.tolist(), (got_a, s.linear_acceleration)
        assert got_w == s.angular_velocity.tolist(), (got_w, s.angular_velocity)
        return msg

    # Warm-up: the first messages after discovery may be lost (best effort), so play samples
    # on a late timeline until the node answers; then jump back in time (a sim reset), which
    # restarts the model as at start-up, and compare from there.
    t_warm = 20_000_000_000
    for k in range(100):
        before = len(received)
        pub.publish(sim_imu(t_warm + k * STEP_NS, *motion(k)))
        try:
            wait_for(lambda: len(received) > before, 0.3, executor, processes=[proc])
            break
        except AssertionError:
            continue
    assert received, 'the imu node never answered during the warm-up'
    del received[:]
    t0 = 1_000_000_000
    pub.publish(sim_imu(t0, *motion(0)))    # back in time: reset; this sample starts the clock
    wait_for(lambda: 'restarted (resets: 1)' in proc.output(), 5.0, executor, processes=[proc],
             describe=lambda: proc.output()[-2000:])
    n = 120
    msgs = []
    for k in range(1, n + 1):
        t = t0 + k * STEP_NS
        msgs.append(expect(exchange(t, *motion(k)), t, *motion(k), STEP_NS * 1e-9))

    cfg = Mpu6050Config(seed=SEED)
    for msg in msgs:
        assert msg.header.frame_id == 'imu_link'
        assert msg.orientation_covariance[0] == -1.0
        la = np.array(msg.linear_acceleration_covariance).reshape(3, 3)
        av = np.array(msg.angular_velocity_covariance).reshape(3, 3)
        # 0.039305^2 + (g0/16384)^2/12 and (0.05 deg/s)^2 + (1/32.8 deg/s)^2/12
        assert np.allclose(la, np.eye(3) * cfg.accel_variance(0.005), rtol=1e-12, atol=0)
        assert la[0, 0] == pytest.approx(1.5449e-3, rel=1e-3), la[0, 0]
        assert av[1, 1] == pytest.approx(7.852e-7, rel=1e-3), av[1, 1]
    # what a user sees: the rate and the specific force, plus noise and the 0.1 deg/s bias
    gy = np.array([m.angular_velocity.y for m in msgs]) - np.array([motion(k)[1][1]
                                                                    for k in range(1, n + 1)])
    assert abs(gy.mean() - cfg.gyro_bias[1]) < 4 * math.sqrt(av[1, 1] / n), gy.mean()

    # a non-finite sample is dropped, counted and logged; it does not move the clock
    t_nan = t0 + (n + 1) * STEP_NS
    pub.publish(sim_imu(t_nan, (float('nan'), 0.0, G), (0.0, 0.0, 0.0)))
    wait_for(lambda: 'dropped a non-finite /sim/imu sample (dropped so far: 1)' in proc.output(),
             5.0, executor, processes=[proc], describe=lambda: proc.output()[-2000:])
    t = t0 + (n + 2) * STEP_NS
    msg = expect(exchange(t, *motion(n + 2)), t, *motion(n + 2), 2 * STEP_NS * 1e-9)
    # dt = 10 ms here: the white-noise variance halves (Nyquist band 50 Hz instead of 100 Hz)
    assert msg.linear_acceleration_covariance[0] == pytest.approx(cfg.accel_variance(0.010),
                                                                  rel=1e-12)
    assert msg.angular_velocity_covariance[4] == pytest.approx(cfg.gyro_variance(0.010),
                                                               rel=1e-12)

    # a repeated stamp is dropped: the next answer is for the next stamp
    pub.publish(sim_imu(t, *motion(n + 2)))
    t = t0 + (n + 3) * STEP_NS
    expect(exchange(t, *motion(n + 3)), t, *motion(n + 3), STEP_NS * 1e-9)
    stamps = [stamp_ns(m.header.stamp) for m in received]
    assert len(stamps) == len(set(stamps)) == n + 2, 'one answer per accepted sample'

    # time going back = sim reset: the model restarts as at start-up
    model.reset()
    t_reset = 500_000_000
    pub.publish(sim_imu(t_reset, *motion(0)))
    wait_for(lambda: 'restarted (resets: 2)' in proc.output(), 5.0, executor, processes=[proc])
    for k in range(1, 4):
        t = t_reset + k * STEP_NS
        expect(exchange(t, *motion(k)), t, *motion(k), STEP_NS * 1e-9)


def test_imu_node_refuses_a_bad_range_with_exit_status_2(ros_env):
    with start_node('bb_imu', 'imu_node', ros_env, params={'gyro_range_dps': 1500}) as proc:
        wait_for(lambda: proc.poll() is not None, 20.0, describe=lambda: proc.output())
        assert proc.poll() == 2, proc.output()
        assert 'gyro_range_dps must be one of [250, 500, 1000, 2000]' in proc.output()


def test_imu_node_rejects_nonsense_at_run_time(imu_graph):
    node, executor, pub, received, proc = imu_graph
    def set_param(name, value):
        return set_parameter(node, executor, '/imu', name, value, processes=[proc])

    bad = set_param('accel_range_g', 5)
    assert not bad.successful and 'accel_range_g' in bad.reason, bad
    bad = set_param('gyro_bias', [0.0, 0.1])
    assert not bad.successful and '3 elements' in bad.reason, bad
    assert set_param('accel_range_g', 4).successful
