"""Ctrl-C (SIGINT) ends a waiting ros2 command quietly with status 0, as ros2cli does.

(Two different topics: the echo's subscription alone makes its topic exist in the graph.)
"""

from bb_common import testing as bbt


def test_sigint_ends_echo_and_hz_quietly(ros_env, cli):
    with cli.start_ros2(['topic', 'echo', '/bb_nothing', 'std_msgs/msg/Float64'], ros_env) as echo, \
            cli.start_ros2(['topic', 'hz', '/bb_nowhere'],
                           dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='1.0')) as hz:
        bbt.wait_for(lambda: 'does not appear' in hz.output(), 15.0,
                     describe=lambda: repr(hz.output()) + repr(echo.output()), processes=[echo, hz])
        echo_status, hz_status = echo.stop(), hz.stop()
    assert (echo_status, cli.log_text(echo)) == (0, ''), cli.log_text(echo)
    assert hz_status == 0, cli.log_text(hz)
    assert cli.log_text(hz) == 'WARNING: topic [/bb_nowhere] does not appear to be published yet\n'
