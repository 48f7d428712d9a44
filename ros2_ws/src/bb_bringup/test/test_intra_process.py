"""bb_bringup.intra_process: local delivery in one process, DDS when anyone else listens.

Real rclpy nodes and a real DDS participant (the test's own domain); the "outside" listener is
a second context in this process, i.e. a second DDS participant, which is what another process
is to the first."""

from __future__ import annotations

import contextlib
import threading
import time

import pytest
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, String

from bb_bringup.intra_process import IntraProcess, compatible
from bb_common.node_runtime import make_executor, spin_nodes

BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin_until(executor, done, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, 'condition not met in time'
        executor.spin_once(timeout_sec=0.05)


@pytest.fixture
def graph(rclpy_context):
    """(registry, publisher node, subscriber node, executor) in the test's context, the
    registry installed (for what the test creates) and attached to the executor."""
    ipc = IntraProcess()
    uninstall = ipc.install()
    try:
        talker = Node('ipc_talker', context=rclpy_context)
        listener = Node('ipc_listener', context=rclpy_context)
        executor = make_executor(rclpy_context)
        executor.add_node(talker)
        executor.add_node(listener)
        ipc.attach(executor)
        yield ipc, talker, listener, executor
        ipc.attach(None)
        for node in (talker, listener):
            with contextlib.suppress(Exception):   # spin_nodes may have removed them
                executor.remove_node(node)
            node.destroy_node()
        with contextlib.suppress(Exception):
            executor.shutdown()
    finally:
        uninstall()


def test_the_dds_matching_rule_for_reliability_and_durability():
    assert compatible(RELIABLE, RELIABLE) and compatible(RELIABLE, BEST_EFFORT)
    assert compatible(BEST_EFFORT, BEST_EFFORT) and not compatible(BEST_EFFORT, RELIABLE)
    assert compatible(LATCHED, RELIABLE) and compatible(LATCHED, LATCHED)
    assert not compatible(RELIABLE, LATCHED)


def test_a_topic_only_this_process_hears_skips_dds_in_order_and_by_reference(graph):
    ipc, talker, listener, executor = graph
    got = []
    listener.create_subscription(Float64, '/ipc_a', got.append, BEST_EFFORT)
    pub = talker.create_publisher(Float64, '/ipc_a', BEST_EFFORT)
    spin_until(executor, lambda: pub.get_subscription_count() == 1)
    sent = [Float64(data=float(i)) for i in range(5)]
    for msg in sent:
        pub.publish(msg)
    spin_until(executor, lambda: len(got) == 5)
    assert [m.data for m in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert all(a is b for a, b in zip(got, sent))          # the objects themselves
    assert ipc.counters['local', '/ipc_a'] == 5 and ipc.counters['dds', '/ipc_a'] == 0


def test_with_a_listener_outside_every_message_goes_over_dds_once_to_each(graph, ros_domain):
    ipc, talker, listener, executor = graph
    inside, outside = [], []
    deep = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    listener.create_subscription(Float64, '/ipc_b', lambda m: inside.append(m.data), deep)
    pub = talker.create_publisher(Float64, '/ipc_b', deep)
    other = Context()
    import rclpy
    rclpy.init(context=other, domain_id=ros_domain)
    try:
        probe = Node('ipc_outside', context=other)
        probe.create_subscription(Float64, '/ipc_b', lambda m: outside.append(m.data), deep)
        probe_ex = make_executor(other)
        probe_ex.add_node(probe)
        deadline = time.monotonic() + 15.0
        while pub.get_subscription_count() < 2:
            assert time.monotonic() < deadline, 'the outside listener never matched'
            executor.spin_once(timeout_sec=0.02)
            probe_ex.spin_once(timeout_sec=0.02)
        for i in range(20):
            pub.publish(Float64(data=float(i)))
        deadline = time.monotonic() + 10.0
        while len(inside) < 20 or len(outside) < 20:
            assert time.monotonic() < deadline, (inside, outside)
            executor.spin_once(timeout_sec=0.02)
            probe_ex.spin_once(timeout_sec=0.02)
        for _ in range(10):   # nothing more arrives: no message came both ways
            executor.spin_once(timeout_sec=0.01)
        assert inside == outside == [float(i) for i in range(20)]
        assert ipc.counters['dds', '/ipc_b'] == 20 and ipc.counters['local', '/ipc_b'] == 0
        probe_ex.remove_node(probe)
        probe.destroy_node()
        probe_ex.shutdown()
    finally:
        other.try_shutdown()


def test_keep_last_drops_the_oldest_and_incompatible_qos_gets_nothing(graph):
    ipc, talker, listener, executor = graph
    last, strict = [], []
    listener.create_subscription(Float64, '/ipc_c', lambda m: last.append(m.data),
                                 QoSProfile(depth=2, reliability=ReliabilityPolicy.BEST_EFFORT))
    listener.create_subscription(Float64, '/ipc_c', lambda m: strict.append(m.data), RELIABLE)
    pub = talker.create_publisher(Float64, '/ipc_c', BEST_EFFORT)
    spin_until(executor, lambda: pub.get_subscription_count() == 1)   # DDS matches one too
    for i in range(6):                  # before the executor runs: a depth of 2 keeps 2
        pub.publish(Float64(data=float(i)))
    spin_until(executor, lambda: len(last) == 2)
    for _ in range(10):
        executor.spin_once(timeout_sec=0.01)
    assert last == [4.0, 5.0] and strict == []            # a reliable reader: no match in DDS


def test_latched_topics_other_types_and_info_callbacks_stay_on_dds(graph):
    ipc, talker, listener, executor = graph
    latched = []
    listener.create_subscription(String, '/ipc_d', lambda m: latched.append(m.data), LATCHED)
    pub_d = talker.create_publisher(String, '/ipc_d', LATCHED)
    spin_until(executor, lambda: pub_d.get_subscription_count() == 1)
    pub_d.publish(String(data='d'))
    spin_until(executor, lambda: latched == ['d'])
    assert not any(key[1] == '/ipc_d' for key in ipc.counters)   # a latched one: not wrapped
    # a callback that takes the message info (which a local hand-over has not) is not local
    # (not spun here: the Jazzy EventsExecutor refuses such callbacks with a SystemError)
    listener.create_subscription(String, '/ipc_e', lambda m, info: None, RELIABLE)
    pub_e = talker.create_publisher(String, '/ipc_e', RELIABLE)
    assert list(ipc.local('/ipc_e')) == []
    spin_until(executor, lambda: pub_e.get_subscription_count() == 1)
    pub_e.publish(String(data='e'))
    assert ipc.counters['dds', '/ipc_e'] == 1 and ipc.counters['local', '/ipc_e'] == 0
    with pytest.raises(TypeError):
        pub_e.publish(Float64(data=1.0))                  # rclpy's own refusal, unchanged


@pytest.mark.timeout(60)   # spin_nodes has no deadline of its own
def test_a_callback_that_raises_ends_the_spin_with_its_exception(graph):
    ipc, talker, listener, executor = graph

    def bad(msg):
        raise RuntimeError(f'bad sample {msg.data}')
    listener.create_subscription(Float64, '/ipc_f', bad, BEST_EFFORT)
    pub = talker.create_publisher(Float64, '/ipc_f', BEST_EFFORT)
    spin_until(executor, lambda: pub.get_subscription_count() == 1)
    for node in (talker, listener):        # spin_nodes adds them itself
        executor.remove_node(node)
    timer = threading.Timer(0.2, lambda: pub.publish(Float64(data=7.0)))   # from a thread
    timer.start()
    try:
        with pytest.raises(RuntimeError, match='bad sample 7.0'):
            spin_nodes([talker, listener], executor, poll=0.05, until=ipc.failed)
    finally:
        timer.cancel()
    assert ipc.counters['local', '/ipc_f'] == 1


def test_a_message_nobody_subscribes_to_is_not_sent(graph):
    ipc, talker, listener, executor = graph
    pub = talker.create_publisher(Float64, '/ipc_g', BEST_EFFORT)
    for i in range(3):
        pub.publish(Float64(data=float(i)))
    assert ipc.counters['none', '/ipc_g'] == 3 and ipc.counters['dds', '/ipc_g'] == 0
    got = []
    listener.create_subscription(Float64, '/ipc_g', lambda m: got.append(m.data), BEST_EFFORT)
    spin_until(executor, lambda: pub.get_subscription_count() == 1)
    pub.publish(Float64(data=9.0))                       # a later subscriber hears what follows
    spin_until(executor, lambda: got == [9.0])
    assert 'intra-process: ' in ipc.summary() and '/ipc_g 1/0/3' in ipc.summary()


def test_a_destroyed_subscription_gets_nothing_it_had_not_taken(graph):
    ipc, talker, listener, executor = graph
    got = []
    sub = listener.create_subscription(Float64, '/ipc_h', lambda m: got.append(m.data),
                                       BEST_EFFORT)
    pub = talker.create_publisher(Float64, '/ipc_h', BEST_EFFORT)
    spin_until(executor, lambda: pub.get_subscription_count() == 1)
    pub.publish(Float64(data=1.0))           # queued, not yet taken
    listener.destroy_subscription(sub)
    for _ in range(10):
        executor.spin_once(timeout_sec=0.01)
    assert got == [] and list(ipc.local('/ipc_h')) == []


def test_the_sims_samples_held_by_a_local_subscriber_do_not_change_after(graph, rclpy_context):
    """A message handed over locally is the object itself: the sim must publish a new one
    each sample, or a subscriber that still holds (or has queued) one sees it change."""
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu, JointState

    from bb_common.stamps import stamp_ns
    from bb_sim.sim_node import SimNode
    ipc, _, listener, executor = graph
    imu, joints = [], []
    listener.create_subscription(Imu, '/sim/imu', imu.append, qos_profile_sensor_data)
    listener.create_subscription(JointState, '/sim/joint_states', joints.append,
                                 qos_profile_sensor_data)
    sim = SimNode(context=rclpy_context, parameter_overrides=[
        Parameter('wait_for_ready', Parameter.Type.BOOL, False)])   # real time, 200 Hz
    try:
        spin_until(executor, lambda: len(imu) >= 20 and len(joints) >= 20)
    finally:
        sim.destroy_node()
    assert ipc.counters['local', '/sim/imu'] >= 20
    for held in (imu, joints):
        stamps = [stamp_ns(m.header.stamp) for m in held]
        assert stamps == sorted(set(stamps)), stamps     # each its own sample, unchanged
