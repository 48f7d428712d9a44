"""The ros2 command's tests: no ``ros2`` daemon outlives the test that caused it.

``ros_env`` is the project's fixture (own ROS_DOMAIN_ID, loopback discovery) plus, at the end of
the test, the shutdown of the daemon of that environment (which any graph verb starts on first
use, as ros2cli does) and a check that its process is gone.
"""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bb_cli_testing as cli  # noqa: E402
from bb_common import testing as bbt  # noqa: E402


@pytest.fixture
def ros_env(ros_domain):
    env = bbt.graph_env(ros_domain)
    try:
        yield env
    finally:
        cli.stop_daemon(env)
