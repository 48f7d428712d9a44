"""``ros2 topic list|info`` and ``ros2 node list|info`` against a real node."""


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
