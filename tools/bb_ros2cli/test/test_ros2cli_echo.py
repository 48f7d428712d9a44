"""``ros2 topic echo`` against a real publisher: the exact text ros2cli prints.

Expected texts are written by hand from ros2cli's format (rosidl_runtime_py.message_to_yaml:
PyYAML block style, fields in .msg order, nested messages indented two spaces, sequences as
``- item`` lines at the key's indentation, then ``---``).
"""

from bb_common import testing as bbt

JOINT_STATE_YAML = ('{header: {stamp: {sec: 12, nanosec: 500}, frame_id: base_link}, '
                    'name: [left_wheel_joint, right_wheel_joint], position: [1.5, -2.0], '
                    'velocity: [0.25, 0.5]}')

JOINT_STATE_TEXT = """\
header:
  stamp:
    sec: 12
    nanosec: 500
  frame_id: base_link
name:
- left_wheel_joint
- right_wheel_joint
position:
- 1.5
- -2.0
velocity:
- 0.25
- 0.5
effort: []
---
"""


def test_echo_once_float64_prints_exactly_ros2cli_text(ros_env, cli):
    with cli.start_talker(ros_env, '/bb_value', 'std_msgs/msg/Float64', '{data: 1.5}', 20):
        result = cli.run_ros2(['topic', 'echo', '/bb_value', '--once'], ros_env)
    assert result.returncode == 0, cli.describe(result)
    assert result.stdout == 'data: 1.5\n---\n', cli.describe(result)
    assert result.stderr == '', cli.describe(result)


def test_echo_once_joint_state_best_effort_publisher(ros_env, cli):
    # A best-effort publisher (like every sensor topic here): echo must match its QoS.
    with cli.start_talker(ros_env, '/bb_joints', 'sensor_msgs/msg/JointState', JOINT_STATE_YAML,
                          20, 'best_effort'):
        result = cli.run_ros2(['topic', 'echo', '/bb_joints', '--once'], ros_env)
        field = cli.run_ros2(['topic', 'echo', '/bb_joints', '--once', '--field',
                              'header.stamp'], ros_env)
        csv = cli.run_ros2(['topic', 'echo', '/bb_joints', 'sensor_msgs/JointState', '--once',
                            '--csv', '--qos-reliability', 'best_effort'], ros_env)
    assert result.returncode == 0, cli.describe(result)
    assert result.stdout == JOINT_STATE_TEXT, cli.describe(result)
    assert "array('d'" not in result.stdout
    assert field.stdout == 'sec: 12\nnanosec: 500\n---\n', cli.describe(field)
    assert csv.stdout == ('12,500,base_link,left_wheel_joint,right_wheel_joint,'
                          '1.5,-2.0,0.25,0.5,\n'), cli.describe(csv)


def test_echo_once_float64_multi_array(ros_env, cli):
    values = ('{layout: {dim: [{label: x, size: 3, stride: 3}], data_offset: 0}, '
              'data: [1.0, 2.5, -3.0]}')
    expected = """\
layout:
  dim:
  - label: x
    size: 3
    stride: 3
  data_offset: 0
data:
- 1.0
- 2.5
- -3.0
---
"""
    with cli.start_talker(ros_env, '/bb_array', 'std_msgs/msg/Float64MultiArray', values, 20):
        result = cli.run_ros2(['topic', 'echo', '/bb_array', 'std_msgs/msg/Float64MultiArray',
                               '--once'], ros_env)
    assert result.returncode == 0, cli.describe(result)
    assert result.stdout == expected, cli.describe(result)


def test_echo_with_type_waits_until_topic_appears(ros_env, cli):
    # Given a type, echo subscribes at once and waits for a publisher (as ros2cli does);
    # without one, an unknown topic is an error (test_ros2cli_daemon.py).
    with cli.start_ros2(['topic', 'echo', '/bb_late', 'std_msgs/msg/Float64', '--once'],
                        ros_env) as echo:
        with cli.start_talker(ros_env, '/bb_late', 'std_msgs/msg/Float64', '{data: -0.25}', 20):
            bbt.wait_for(lambda: echo.poll() is not None, 30.0, describe=lambda: echo.output())
        assert echo.proc.returncode == 0, cli.log_text(echo)
        assert cli.log_text(echo) == 'data: -0.25\n---\n'


def test_echo_goes_through_a_running_daemon_with_the_same_text(ros_env, cli):
    """With a daemon up, ``topic echo`` creates no participant of its own: the daemon's node
    subscribes and forwards (its ``streams`` count grows); ``--no-daemon`` subscribes itself.
    Both print ros2cli's text, ``--field`` and ``--once`` included."""
    from bb_ros2cli import daemon
    with cli.start_talker(ros_env, '/bb_joints', 'sensor_msgs/msg/JointState', JOINT_STATE_YAML,
                          20, 'best_effort'):
        daemon.spawn(ros_env, timeout=20.0)
        bbt.wait_for(lambda: cli.run_ros2(['topic', 'list'], ros_env).stdout.count('/bb_joints')
                     == 1, 30.0)
        before = daemon.status(ros_env)['streams']
        got = cli.run_ros2(['topic', 'echo', '/bb_joints', '--once'], ros_env)
        assert (got.returncode, got.stdout, got.stderr) == (0, JOINT_STATE_TEXT, ''), \
            cli.describe(got)
        field = cli.run_ros2(['topic', 'echo', '/bb_joints', '--once', '--field',
                              'header.frame_id'], ros_env)
        assert (field.returncode, field.stdout) == (0, 'base_link\n---\n'), cli.describe(field)
        assert daemon.status(ros_env)['streams'] == before + 2
        direct = cli.run_ros2(['topic', 'echo', '/bb_joints', '--once', '--no-daemon'], ros_env)
        assert (direct.returncode, direct.stdout) == (0, JOINT_STATE_TEXT), cli.describe(direct)
        assert daemon.status(ros_env)['streams'] == before + 2


def test_an_echo_that_ends_without_a_message_ends_the_daemons_subscription(ros_env, test_node,
                                                                          cli):
    """``--timeout`` with no publisher: the command ends after it, and the daemon notices the
    closed connection and drops its subscription (none is left behind)."""
    from bb_ros2cli import daemon
    node, executor = test_node
    daemon.spawn(ros_env, timeout=20.0)
    before = daemon.status(ros_env)['streams']
    got = cli.run_ros2(['topic', 'echo', '/bb_quiet', 'std_msgs/msg/Float64', '--timeout', '1'],
                       ros_env)
    assert (got.returncode, got.stdout) == (0, ''), cli.describe(got)
    assert daemon.status(ros_env)['streams'] == before + 1
    bbt.wait_for(lambda: node.count_subscribers('/bb_quiet') == 0, 10.0, executor,
                 describe=lambda: f'{node.count_subscribers("/bb_quiet")} subscribers left')


RELIABILITY_FALLBACK = ('Some, but not all, publishers are offering '
                        'QoSReliabilityPolicy.RELIABLE. Falling back to '
                        'QoSReliabilityPolicy.BEST_EFFORT as it will connect to all publishers\n')


def test_the_qos_fall_back_warning_is_printed_through_the_daemon(ros_env, cli):
    """A reliable and a best-effort publisher on one topic: ros2cli warns that it falls back to
    best effort. Through the daemon (which chooses the QoS) the command prints the same line.
    (``--no-daemon`` prints it only when its fresh participant has seen both publishers by the
    time it subscribes, as ros2cli's: not asserted.)"""
    from bb_ros2cli import daemon
    with cli.start_talker(ros_env, '/bb_mixed', 'std_msgs/msg/Float64', '{data: 2.5}', 20), \
            cli.start_talker(ros_env, '/bb_mixed', 'std_msgs/msg/Float64', '{data: 2.5}', 20,
                             'best_effort'):
        daemon.spawn(ros_env, timeout=20.0)
        bbt.wait_for(lambda: cli.run_ros2(['topic', 'info', '/bb_mixed'], ros_env).stdout
                     .count('Publisher count: 2') == 1, 30.0)
        got = cli.run_ros2(['topic', 'echo', '/bb_mixed', '--once'], ros_env)
        direct = cli.run_ros2(['topic', 'echo', '/bb_mixed', '--once', '--no-daemon'], ros_env)
    assert (got.returncode, got.stdout) == (0, RELIABILITY_FALLBACK + 'data: 2.5\n---\n'), \
        cli.describe(got)
    assert direct.returncode == 0 and direct.stdout.endswith('data: 2.5\n---\n'), \
        cli.describe(direct)
