"""bb_bringup.shared_clock: one /clock subscription for the time sources of several nodes,
each node's use_sim_time still its own. Real rclpy nodes over DDS (the test's own domain)."""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from bb_bringup.shared_clock import SharedClock
from bb_common.node_runtime import make_executor

SIM_TIME = [Parameter('use_sim_time', Parameter.Type.BOOL, True)]


def clock_subscriptions(nodes) -> list:
    return [n.get_name() for n in nodes for s in n.subscriptions if s.topic_name == '/clock']


def now_ns(node) -> int:
    return node.get_clock().now().nanoseconds


def test_one_subscription_sets_every_clock_and_use_sim_time_stays_per_node(rclpy_context):
    ctx = rclpy_context
    nodes = [Node(name, context=ctx, parameter_overrides=SIM_TIME)
             for name in ('shared_a', 'shared_b', 'shared_c')]
    wall = Node('shared_wall', context=ctx)          # use_sim_time false: system time
    sim = Node('shared_sim', context=ctx)
    pub = sim.create_publisher(Clock, '/clock',
                               QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    everyone = [*nodes, wall]
    assert len(clock_subscriptions(everyone)) == 3    # rclpy: one per node with sim time
    shared = SharedClock()
    for node in everyone:
        shared.add(node)
    assert clock_subscriptions(everyone) == ['shared_a']
    executor = make_executor(ctx)
    for node in [*everyone, sim]:
        executor.add_node(node)

    def publish_until(seconds, followers):
        """Publish /clock = ``seconds`` until every follower's clock reads it."""
        msg = Clock()
        msg.clock.sec = seconds
        deadline = time.monotonic() + 10.0
        while any(now_ns(n) != seconds * 10 ** 9 for n in followers):
            assert time.monotonic() < deadline, [now_ns(n) for n in followers]
            pub.publish(msg)
            executor.spin_until_future_complete(_never(), timeout_sec=0.05)

    try:
        publish_until(5, nodes)
        assert now_ns(wall) > 10 ** 15                  # the system time, not /clock's
        a, b, c = nodes
        assert b.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])[0] \
            .successful
        publish_until(7, [a, c])
        assert now_ns(b) > 10 ** 15                     # b left sim time on its own
        b.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        publish_until(9, nodes)                          # ... and follows /clock again
        assert clock_subscriptions(everyone) == ['shared_a']
        executor.remove_node(a)
        shared.remove(a)                                 # its host goes: another takes over
        a.destroy_node()
        assert clock_subscriptions([b, c, wall]) == ['shared_b']
        publish_until(11, [b, c])
    finally:
        executor.shutdown()
        for node in [*everyone[1:], sim]:
            node.destroy_node()


def _never():
    from rclpy.task import Future
    return Future()
