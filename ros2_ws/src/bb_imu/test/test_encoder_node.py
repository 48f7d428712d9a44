"""Node test of ``encoders`` over real DDS: /sim/joint_states in, /joint_states out.

The test plays the simulator, one sample at a time, and checks each answer against the pure
encoder model run here on the same inputs, and against the truth (one tick per window)."""

import math

import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from bb_common.testing import set_parameter, start_node, wait_for
from bb_imu.encoder import EncoderConfig, EncoderModel

NAMES = ['left_wheel_joint', 'right_wheel_joint']
STEP_NS = 5_000_000          # 200 Hz
SPEED = (3.0, -2.0)          # rad/s


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def sim_joints(t_ns, position, velocity=None, names=NAMES):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.name = list(names)
    msg.position = [float(p) for p in position]
    msg.velocity = [float(v) for v in (velocity if velocity is not None else [0.0] * len(position))]
    return msg


def truth(k):
    t = k * STEP_NS * 1e-9
    return [0.05 + SPEED[0] * t, -0.02 + SPEED[1] * t]


@pytest.fixture
def encoder_graph(ros_env, test_node):
    node, executor = test_node
    received = []
    sub = node.create_subscription(JointState, '/joint_states', received.append,
                                   qos_profile_sensor_data)
    pub = node.create_publisher(JointState, '/sim/joint_states', qos_profile_sensor_data)
    with start_node('bb_imu', 'encoder_node', ros_env) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1,
                 20.0, executor, processes=[proc], describe=lambda: 'encoder node not discovered')
        yield node, executor, pub, received, proc


def test_encoder_node_counts_and_speeds_as_the_model(encoder_graph):
    node, executor, pub, received, proc = encoder_graph

    def exchange(msg):
        before = len(received)
        pub.publish(msg)
        wait_for(lambda: len(received) > before, 5.0, executor, processes=[proc],
                 describe=lambda: f'no /joint_states for stamp {stamp_ns(msg.header.stamp)}')
        assert len(received) == before + 1
        return received[-1]

    # Warm-up on a late timeline until the node answers (first messages after discovery may be
    # lost), then jump back in time: a sim reset restarts the counters.
    for k in range(100):
        before = len(received)
        pub.publish(sim_joints(30_000_000_000 + k * STEP_NS, [0.0, 0.0]))
        try:
            wait_for(lambda: len(received) > before, 0.3, executor, processes=[proc])
            break
        except AssertionError:
            continue
    assert received, 'the encoder node never answered during the warm-up'

    cfg = EncoderConfig()                      # 562 counts/rev, window 10
    model = EncoderModel(cfg, n=2)
    t0 = 2_000_000_000
    worst = 0.0
    for k in range(60):
        t = t0 + k * STEP_NS
        out = exchange(sim_joints(t, truth(k), SPEED))
        pos, vel = model.update(truth(k), None if k == 0 else STEP_NS * 1e-9)
        assert stamp_ns(out.header.stamp) == t
        assert list(out.name) == NAMES
        assert list(out.position) == pos.tolist(), (k, list(out.position), pos)
        assert list(out.velocity) == vel.tolist(), (k, list(out.velocity), vel)
        # quantised: a whole number of ticks, never more than a tick from the truth
        ticks = np.array(out.position) / cfg.tick
        assert np.allclose(ticks, np.round(ticks), atol=1e-9)
        assert np.all(np.abs(np.array(out.position) - truth(k)) < cfg.tick), k
        if k >= cfg.speed_window:
            err = np.abs(np.array(out.velocity) - SPEED)
            worst = max(worst, float(err.max()))
    bound = cfg.tick / (cfg.speed_window * STEP_NS * 1e-9)
    assert worst <= bound * (1 + 1e-9), (
        f'speed error {worst:.3f} rad/s, one tick per window = {bound:.3f} rad/s')
    assert 'resets: 1' in proc.output(), proc.output()[-2000:]

    # invalid samples are dropped and counted; a repeated stamp is dropped
    k = 60
    t_bad = t0 + k * STEP_NS
    pub.publish(sim_joints(t_bad, [float('nan'), 0.0]))
    pub.publish(sim_joints(t_bad, [0.0]))
    wait_for(lambda: '2 names but 1 positions (dropped so far: 2)' in proc.output(),
             5.0, executor, processes=[proc], describe=lambda: proc.output()[-2000:])
    assert 'non-finite position (dropped so far: 1)' in proc.output()
    out = exchange(sim_joints(t_bad, truth(k), SPEED))
    pos, vel = model.update(truth(k), STEP_NS * 1e-9)
    assert list(out.position) == pos.tolist() and list(out.velocity) == vel.tolist()
    pub.publish(sim_joints(t_bad, truth(k), SPEED))     # repeated stamp
    out = exchange(sim_joints(t_bad + STEP_NS, truth(k + 1), SPEED))
    assert stamp_ns(out.header.stamp) == t_bad + STEP_NS
    stamps = [stamp_ns(m.header.stamp) for m in received]
    assert len(stamps) == len(set(stamps)), 'one answer per accepted sample'


def test_encoder_node_full_quadrature_parameters(ros_env, test_node):
    node, executor = test_node
    received = []
    node.create_subscription(JointState, '/joint_states', received.append,
                             qos_profile_sensor_data)
    pub = node.create_publisher(JointState, '/sim/joint_states', qos_profile_sensor_data)
    params = {'counts_per_rev': 2248, 'reverse_edge_offset': 0.0, 'speed_window': 4}
    with start_node('bb_imu', 'encoder_node', ros_env, params=params) as proc:
        wait_for(lambda: pub.get_subscription_count() >= 1, 20.0, executor, processes=[proc])
        tick = 2 * math.pi / 2248
        k = 0
        # an angle of exactly 7.5 ticks backward: full quadrature gives floor = -8 ticks
        while not received and k < 100:
            pub.publish(sim_joints(1_000_000_000 + k * STEP_NS, [-7.5 * tick, 3.25 * tick]))
            k += 1
            try:
                wait_for(lambda: bool(received), 0.3, executor, processes=[proc])
            except AssertionError:
                pass
        assert received, 'no answer'
        ticks = np.array(received[-1].position) / tick
        assert np.allclose(ticks, [-8.0, 3.0]), ticks


def test_encoder_node_parameters_at_run_time(encoder_graph):
    """``ros2 param set`` on a running node: an out-of-range value is refused with the reason and
    changes nothing; a valid change restarts the counters with the new configuration."""
    node, executor, pub, received, proc = encoder_graph

    def set_param(name, value):
        return set_parameter(node, executor, '/encoders', name, value, processes=[proc])

    def answer(msg, timeout=5.0):
        before = len(received)
        pub.publish(msg)
        wait_for(lambda: len(received) > before, timeout, executor, processes=[proc])
        return received[-1]

    for k in range(100):                      # until the node answers (discovery)
        try:
            answer(sim_joints(1_000_000_000 + k * STEP_NS, [0.0, 0.0]), 0.3)
            break
        except AssertionError:
            continue
    assert received, 'the encoder node never answered'
    bad = set_param('speed_window', 0)
    assert not bad.successful and 'speed_window' in bad.reason, bad
    assert set_param('counts_per_rev', 2248).successful
    assert set_param('speed_window', 4).successful
    cfg = EncoderConfig(counts_per_rev=2248, speed_window=4)
    model = EncoderModel(cfg, n=2)
    t0 = 5_000_000_000
    for k in range(12):
        out = answer(sim_joints(t0 + k * STEP_NS, truth(k), SPEED))
        pos, vel = model.update(truth(k), None if k == 0 else STEP_NS * 1e-9)
        assert list(out.position) == pos.tolist(), (k, list(out.position), pos)
        assert list(out.velocity) == vel.tolist(), (k, list(out.velocity), vel)
