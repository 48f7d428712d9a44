"""Fixtures shared by every test of the project (package tests and integration tests).

Every test that touches DDS gets its own ROS_DOMAIN_ID (held machine-wide for the test's
duration) and discovery restricted to this machine. The test process itself never talks on
the default domain: ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE are set for it at start, and
its participants use the workspace's Fast DDS profile as the node processes do (graph_env).
"""

import os

import pytest

from bb_common import testing as bbt

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop(bbt.DDS_PROFILE_VARIABLE, None)
os.environ.update(bbt.dds_profile_env(os.environ))


@pytest.fixture
def ros_domain():
    """An exclusive ROS_DOMAIN_ID for this test (and no ``ros2`` daemon of it left after)."""
    lease = bbt.allocate_domain()
    try:
        yield lease.domain_id
    finally:
        try:
            from bb_ros2cli import daemon
            daemon.shutdown(bbt.graph_env(lease.domain_id))
        except ImportError:
            pass
        lease.release()


@pytest.fixture
def ros_env(ros_domain):
    """Environment for node processes of this test (own domain, loopback discovery)."""
    return bbt.graph_env(ros_domain)


@pytest.fixture
def rclpy_context(ros_domain):
    """An rclpy Context of its own in this test's domain, shut down afterwards."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


@pytest.fixture
def test_node(rclpy_context):
    """A node plus a single-threaded executor in the test's own context: (node, executor)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    node = Node('bb_test_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
