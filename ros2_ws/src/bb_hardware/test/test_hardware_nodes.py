"""Node tests of the three hardware nodes over real DDS, on emulated devices.

The test plays the simulator (``/sim/imu``, ``/sim/joint_states``) and the controller
(``/wheel_pwm``) and checks what the nodes publish against the pure models run here."""

import math
import signal

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from bb_common.testing import start_node, wait_for
from bb_imu.encoder import EncoderConfig, EncoderModel
from bb_imu.mpu6050 import Mpu6050, Mpu6050Config

STEP_NS = 5_000_000
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE)


def stamp(msg, t_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def sim_imu(t_ns, k):
    theta = 0.05 * math.sin(0.3 * k)
    msg = stamp(Imu(), t_ns)
    msg.linear_acceleration.x = -9.81 * math.sin(theta)
    msg.linear_acceleration.z = 9.81 * math.cos(theta)
    msg.angular_velocity.y = 3.0 * math.cos(0.3 * k)
    return msg


def t_of(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def play_imu(node, executor, proc, pub, received, t0, n):
    """Publish n samples one by one (waiting for each answer after the first); return the
    answers by stamp."""
    answers = {}
    for k in range(n):
        t = t0 + k * STEP_NS
        pub.publish(sim_imu(t, k))
        wait_for(lambda: received and t_of(received[-1]) == t, 5.0, executor,
                 processes=[proc], describe=lambda: f'no /imu/data_raw for sample {k}')
        answers[t] = received[-1]
    return answers


def imu_probe(node):
    received = []
    node.create_subscription(Imu, '/imu/data_raw', received.append, qos_profile_sensor_data)
    pub = node.create_publisher(Imu, '/sim/imu', qos_profile_sensor_data)
    return pub, received


def warm_up(executor, proc, pub, received, t_base):
    """Best-effort links lose the first messages: play a late timeline until answered."""
    for k in range(200):
        before = len(received)
        pub.publish(sim_imu(t_base + k * STEP_NS, k))
        try:
            wait_for(lambda: len(received) > before, 0.3, executor, processes=[proc])
            return
        except AssertionError:
            continue
    raise AssertionError(f'the imu node never answered; output:\n{proc.output()[-2000:]}')


def test_mpu6050_node_on_the_emulated_chip_publishes_what_imu_node_would(ros_env, test_node):
    node, executor = test_node
    pub, received = imu_probe(node)
    diags = []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    with start_node('bb_hardware', 'mpu6050_node', ros_env,
                    params={'device': 'emulated', 'seed': 4,
                            'emulated_fail_every': 4}) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1, 20.0, executor, processes=[proc])
        warm_up(executor, proc, pub, received, 50_000_000_000)
        # a jump back in time (a sim reset) restarts the chip's noise model as at power-up;
        # that sample starts the clock again
        t0 = 1_000_000_000
        pub.publish(sim_imu(t0 - STEP_NS, 0))
        wait_for(lambda: 'noise model restarted' in proc.output(), 5.0, executor,
                 processes=[proc], describe=lambda: proc.output()[-2000:])
        del received[:]
        answers = play_imu(node, executor, proc, pub, received, t0, 80)
        model = Mpu6050(Mpu6050Config(seed=4))
        assert len(answers) == 80
        for k in range(80):
            msg = answers[t0 + k * STEP_NS]
            ideal = sim_imu(0, k)
            s = model.sample((ideal.linear_acceleration.x, 0.0, ideal.linear_acceleration.z),
                             (0.0, ideal.angular_velocity.y, 0.0), STEP_NS * 1e-9)
            got = [msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z]
            assert got == s.angular_velocity.tolist(), (k, got, s.angular_velocity)
            assert msg.linear_acceleration.z == s.linear_acceleration[2]
            assert msg.header.frame_id == 'imu_link' and msg.orientation_covariance[0] == -1.0
            assert np.allclose(np.array(msg.angular_velocity_covariance).reshape(3, 3),
                               np.eye(3) * Mpu6050Config().gyro_variance(0.005), rtol=1e-12)
        # every fourth I2C transaction failed: counted, retried, reported
        wait_for(lambda: any(int(dict((v.key, v.value) for v in d.status[0].values)
                                 .get('i2c_errors', 0)) > 10 for d in diags), 10.0, executor,
                 processes=[proc], describe=lambda: f'{len(diags)} diagnostics')
        values = {v.key: v.value for v in diags[-1].status[0].values}
        assert int(values['failed_reads']) == 0 and int(values['retries']) > 10, values


def test_mpu6050_node_exits_clearly_when_the_device_goes_away(ros_env, test_node):
    node, executor = test_node
    pub, received = imu_probe(node)
    with start_node('bb_hardware', 'mpu6050_node', ros_env,
                    params={'device': 'emulated', 'emulated_fail_after': 30,
                            'fail_after': 0.05}) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1, 20.0, executor, processes=[proc])
        k = 0
        while proc.poll() is None and k < 2000:
            pub.publish(sim_imu(1_000_000_000 + k * STEP_NS, k))
            executor.spin_once(timeout_sec=0.005)
            k += 1
        wait_for(lambda: proc.poll() is not None, 10.0)
        assert proc.poll() == 3, proc.output()[-2000:]
        assert 'I2C bus 1 (/dev/i2c-1), address 0x68 stopped answering' in proc.output()
        assert len(received) <= 30    # nothing after the device went away


def test_mpu6050_node_without_a_bus_names_bus_and_address(ros_env):
    with start_node('bb_hardware', 'mpu6050_node', ros_env,
                    params={'i2c_bus': 250, 'i2c_address': 0x69}) as proc:
        wait_for(lambda: proc.poll() is not None, 20.0)
        assert proc.poll() == 3, proc.output()
        assert 'I2C bus 250 (/dev/i2c-250)' in proc.output(), proc.output()


def test_motor_driver_pins_follow_wheel_pwm_refuse_bad_commands_time_out_and_stop_at_zero(
        ros_env, test_node):
    node, executor = test_node
    duty = []
    node.create_subscription(Float64MultiArray, '/emulated/wheel_pwm',
                             lambda m: duty.append(list(m.data)), COMMAND_QOS)
    pub = node.create_publisher(Float64MultiArray, '/wheel_pwm', COMMAND_QOS)

    def send(*values):
        pub.publish(Float64MultiArray(data=list(values)))

    params = {'device': 'emulated', 'dead_zone_offset': 0.05, 'command_timeout': 0.3,
              'right_invert': True}
    with start_node('bb_hardware', 'motor_driver_node', ros_env, params=params) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1 and duty is not None, 20.0, executor,
                 processes=[proc])
        wait_for(lambda: (send(0.5, -0.25) or True) and duty and duty[-1] == [0.55, -0.3],
                 10.0, executor, processes=[proc], describe=lambda: f'{duty[-3:]}')
        # timeout: nothing for command_timeout -> zero
        wait_for(lambda: duty[-1] == [0.0, 0.0], 5.0, executor, processes=[proc])
        for bad in ([0.2], [math.nan, 0.0], [0.0, math.inf], [1.5, 0.0]):
            send(*bad)
        wait_for(lambda: 'refused so far' in proc.output(), 5.0, executor, processes=[proc])
        assert duty[-1] == [0.0, 0.0]
        send(-0.4, 0.4)
        wait_for(lambda: duty[-1] == [-0.45, 0.45], 5.0, executor, processes=[proc])
        n = len(duty)
        # keep commanding so that only the SIGTERM can stop the motors
        for _ in range(5):
            send(-0.4, 0.4)
            executor.spin_once(timeout_sec=0.02)
        proc.proc.send_signal(signal.SIGTERM)
        wait_for(lambda: proc.poll() is not None, 10.0, executor)
        assert proc.poll() == 0, proc.output()[-2000:]
        # the pins read back at zero as the node stopped (the last emulated message may be
        # lost with the process; the pins are what the motors see)
        assert 'node stopping: motors off, pins (dir_a, dir_b, pwm) now ' \
               '[(0, 0, 0.0), (0, 0, 0.0)]' in proc.output(), proc.output()[-2000:]
        assert len(duty) >= n
        assert 'H-bridge: left pins [17, 27, 12]' in proc.output()


WHEELS = ['left_wheel_joint', 'right_wheel_joint']


def _joint_states_io(node):
    """A /joint_states listener (the messages, in order) and a /sim/joint_states publisher."""
    received = []
    node.create_subscription(JointState, '/joint_states', received.append,
                             qos_profile_sensor_data)
    return received, node.create_publisher(JointState, '/sim/joint_states',
                                           qos_profile_sensor_data)


def _wheel_sample(t, left, right):
    """A /sim/joint_states of both wheels at ``left``, ``right`` [rad], stamped ``t``."""
    msg = stamp(JointState(), t)
    msg.name = WHEELS
    msg.position = [left, right]
    return msg


def test_encoder_gpio_node_counts_mock_edges_as_the_encoder_model(ros_env, test_node):
    node, executor = test_node
    received, pub = _joint_states_io(node)
    names = WHEELS

    sample = _wheel_sample

    def motion(k):   # rolling forward, the right wheel dithering back and forth
        return 0.02 * k + 0.3 * math.sin(0.05 * k), 0.004 * math.sin(0.4 * k)

    with start_node('bb_hardware', 'encoder_gpio_node', ros_env,
                    params={'device': 'emulated', 'decoding': 'report',
                            'right_invert': True}) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1, 20.0, executor, processes=[proc])
        for k in range(200):     # warm-up on a late timeline until answered
            before = len(received)
            pub.publish(sample(90_000_000_000 + k * STEP_NS, 0.0, 0.0))
            try:
                wait_for(lambda: len(received) > before, 0.3, executor, processes=[proc])
                break
            except AssertionError:
                continue
        t0 = 1_000_000_000
        model = EncoderModel(EncoderConfig(counts_per_rev=562, reverse_edge_offset=0.5))
        for k in range(150):
            before = len(received)
            pub.publish(sample(t0 + k * STEP_NS, *motion(k)))   # k = 0: back in time, restart
            wait_for(lambda: len(received) > before, 5.0, executor, processes=[proc])
            msg = received[-1]
            # the right encoder is mounted mirrored (right_invert): it sees minus the wheel
            # angle, and the node turns its count back
            left, right = motion(k)
            pos, vel = model.update((left, -right), None if k == 0 else STEP_NS * 1e-9)
            pos, vel = pos * [1, -1], vel * [1, -1]
            assert t_of(msg) == t0 + k * STEP_NS and list(msg.name) == names
            assert np.allclose(msg.position, pos, rtol=0, atol=1e-12), (k, msg.position, pos)
            assert np.allclose(msg.velocity, vel, rtol=0, atol=1e-9), (k, msg.velocity, vel)
        assert abs(received[-1].position[0] - motion(149)[0]) < 2 * math.pi / 562 * 1.01


def test_encoder_gpio_node_starts_and_restarts_on_any_wheel_angle(ros_env, test_node):
    """The emulation puts the mock pins at the wheel's position on the first sample and after a
    sim reset. A position whose A/B levels differ from the pins' (pulled-up, A = B = 1) makes
    edges there; the node must go on counting (it hung: the edge callback waited for the lock
    its own start held, and /joint_states stopped for good)."""
    node, executor = test_node
    received, pub = _joint_states_io(node)
    names = WHEELS
    tick = 2 * math.pi / 562

    sample = _wheel_sample

    with start_node('bb_hardware', 'encoder_gpio_node', ros_env,
                    params={'device': 'emulated'}) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1, 20.0, executor, processes=[proc])
        # the first sample heard: just behind the zero (A low, B high), repeated until heard
        start = (-1e-9, -0.6 * tick)
        for k in range(40):     # 12 s at most: a hung node answers none
            pub.publish(sample(1_000_000_000 + k * STEP_NS, *start))
            try:
                wait_for(lambda: received, 0.3, executor, processes=[proc])
                break
            except AssertionError:
                continue
        assert received, 'no /joint_states for a first sample behind the zero'
        model = EncoderModel(EncoderConfig(counts_per_rev=562, reverse_edge_offset=0.0))  # x1
        t0 = t_of(received[-1])
        for restart, base in ((False, t0), (True, 500_000_000)):   # then a sim reset
            model.reset()
            for k in range(40):
                left, right = start[0] - 0.01 * k, start[1] + 0.013 * k
                if restart:
                    left, right = left + 1.5 * tick, right - 2.3 * tick
                if k == 0 and not restart:
                    msg = received[-1]     # the sample already answered above
                else:
                    before = len(received)
                    pub.publish(sample(base + k * STEP_NS, left, right))
                    wait_for(lambda: len(received) > before, 5.0, executor, processes=[proc],
                             describe=lambda: f'no /joint_states for sample {k} '
                                              f'(restart {restart})')
                    msg = received[-1]
                pos, _ = model.update((left, right), None if k == 0 else STEP_NS * 1e-9)
                assert t_of(msg) == base + k * STEP_NS, (restart, k)
                assert np.allclose(msg.position, pos, rtol=0, atol=1e-12), \
                    (restart, k, list(msg.position), pos)
