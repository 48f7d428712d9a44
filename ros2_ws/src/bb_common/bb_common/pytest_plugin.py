"""pytest fixtures for tests that talk to a ROS 2 graph: ``-p bb_common.pytest_plugin``.

Loaded by every package's ``pytest.ini`` (so ``colcon test --packages-select PKG`` needs nothing
outside the package and its dependencies) and by the repository's ``pytest.ini`` (one run of
everything). The helpers themselves are :mod:`bb_common.testing`.

Every test that touches DDS gets its own ROS_DOMAIN_ID (held machine-wide for the test's
duration) and discovery restricted to this machine. The test process itself never talks on
the default domain: ROS_AUTOMATIC_DISCOVERY_RANGE is set for it before collection, and its
participants use the workspace's Fast DDS profile as the node processes do (``graph_env``).

Fixtures: ``ros_domain`` (the leased id), ``ros_env`` (a node process's environment),
``rclpy_context`` (an rclpy Context of the test's own) and ``test_node`` ((node, executor)).
"""

from __future__ import annotations

import os

import pytest

from bb_common import testing as bbt


def pytest_configure(config):
    """Keep the test process's own DDS traffic on this machine, with the workspace profile."""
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
        except ImportError:   # the project's ros2 command is not installed: no daemon to stop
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
