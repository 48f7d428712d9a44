"""``ros2 topic list|info`` and ``ros2 node list|info`` against a real node."""

from bb_common import testing as bbt


def test_topic_and_node_introspection(ros_env, cli):
    with cli.start_talker(ros_env, '/bb_info', 'std_msgs/msg/Float64', '{data: 2.0}', 10,
                          'best_effort'):
        info = cli.run_ros2(['topic', 'info', '/bb_info'], ros_env)
        verbose = cli.run_ros2(['topic', 'info', '/bb_info', '--verbose'], ros_env)
        # List verbs show what was discovered within --spin-time; Fast DDS on a loaded machine
        # sometimes needs ~2 s to discover a participant, hence 3 s here (both at once).
        with cli.start_ros2(['topic', 'list', '-t', '--spin-time', '3'], ros_env) as lister, \
                cli.start_ros2(['node', 'list', '--spin-time', '3'], ros_env) as node_lister:
            assert lister.proc.wait(timeout=20) == 0 and node_lister.proc.wait(timeout=20) == 0
        listed, nodes = cli.log_text(lister), cli.log_text(node_lister)
        node_info = cli.run_ros2(['node', 'info', '/bb_cli_talker'], ros_env)
    assert info.stdout == ('Type: std_msgs/msg/Float64\nPublisher count: 1\n'
                           'Subscription count: 0\n'), cli.describe(info)
    lines = verbose.stdout.splitlines()
    assert lines[:6] == ['Type: std_msgs/msg/Float64', '', 'Publisher count: 1', '',
                         'Node name: bb_cli_talker', 'Node namespace: /'], cli.describe(verbose)
    assert '  Reliability: BEST_EFFORT' in lines, cli.describe(verbose)
    assert lines[-2:] == ['Subscription count: 0', ''], cli.describe(verbose)
    assert '/bb_info [std_msgs/msg/Float64]' in listed.splitlines(), listed
    # The command's own node is hidden (_ros2cli_<pid>), as in ros2cli.
    assert nodes.splitlines() == ['/bb_cli_talker'], nodes
    assert node_info.stdout.startswith(
        '/bb_cli_talker\n  Subscribers:\n\n  Publishers:\n    /bb_info: std_msgs/msg/Float64\n'
        '    /parameter_events: rcl_interfaces/msg/ParameterEvent\n'
        '    /rosout: rcl_interfaces/msg/Log\n  Service Servers:\n'), cli.describe(node_info)
    assert node_info.stdout.endswith('  Action Servers:\n\n  Action Clients:\n\n')

    missing = cli.run_ros2(['topic', 'info', '/bb_absent'],
                           dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='0.5'))
    assert (missing.returncode, missing.stderr) == (1, "Unknown topic '/bb_absent'\n")


def test_hidden_names_as_rclpy_decides():
    """``graph.is_hidden`` (which does not import rclpy) agrees with rclpy's rule."""
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
    from bb_ros2cli import graph
    names = ['/a', '/_a', '/a/_b', '/a_/b', '_a', 'a', '/', '', '//', '/a//_b', '/__x', '/a/b_',
             '/_ros2cli_12', '/ns/_hidden/t', '/tilt', '/x/y/z']
    assert [graph.is_hidden(n) for n in names] == [topic_or_service_is_hidden(n) for n in names]


def test_node_verbs_answered_by_the_daemon_do_not_load_rclpy(ros_env, cli):
    """``node list`` and ``node info`` from the daemon's cache: the command never imports rclpy
    (0.06 s of its CPU; tools/bb_ros2cli/README.md, "CPU priority"), and prints the same."""
    import subprocess
    import sys
    from bb_ros2cli import daemon
    code = ('import sys; from bb_ros2cli.cli import main; rc = main(sys.argv[1:]); '
            'print("rclpy" in sys.modules, rc)')
    with cli.start_talker(ros_env, '/bb_info', 'std_msgs/msg/Float64', '{data: 2.0}', 10):
        daemon.spawn(ros_env, timeout=20.0)
        bbt.wait_for(lambda: '/bb_cli_talker' in cli.run_ros2(['node', 'list'], ros_env).stdout,
                     30.0)
        for verb in (['node', 'list'], ['node', 'info', '/bb_cli_talker']):
            got = subprocess.run([sys.executable, '-c', code, *verb], capture_output=True,
                                 text=True, timeout=30, env=dict(ros_env, BB_ROS2_SESSION='0'))
            expected = cli.run_ros2(verb, ros_env).stdout
            assert got.stdout == expected + 'False 0\n', (verb, got.stdout, got.stderr)
