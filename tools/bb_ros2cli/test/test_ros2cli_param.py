"""``ros2 param list|get|set|describe`` on a live node through its parameter services."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bb_cli_testing as cli  # noqa: E402
import bb_graph_testing as bbt  # noqa: E402

NODE = '/bb_cli_param_node'


def _remote_value(test_node, name):
    """The parameter's value as the node itself reports it (independent of the ros2 command)."""
    from rcl_interfaces.srv import GetParameters
    node, executor = test_node
    client = node.create_client(GetParameters, f'{NODE}/get_parameters')
    bbt.wait_for(client.service_is_ready, 10.0, executor=executor)
    future = client.call_async(GetParameters.Request(names=[name]))
    bbt.wait_for(future.done, 10.0, executor=executor)
    return future.result().values[0]


def test_param_set_changes_live_node_and_refusal_prints_reason(ros_env, test_node):
    with cli.start_param_node(ros_env) as proc:
        got = cli.run_ros2(['param', 'get', NODE, 'mode'], ros_env)
        assert (got.returncode, got.stdout) == (0, 'String value is: lqr\n'), cli.describe(got)

        ok = cli.run_ros2(['param', 'set', NODE, 'mode', 'pid'], ros_env)
        assert (ok.returncode, ok.stdout, ok.stderr) == (0, 'Set parameter successful\n', ''), \
            cli.describe(ok)
        assert _remote_value(test_node, 'mode').string_value == 'pid'

        refused = cli.run_ros2(['param', 'set', NODE, 'mode', 'bang_bang'], ros_env)
        assert refused.returncode == 0, cli.describe(refused)
        assert refused.stdout == ''
        assert refused.stderr == ("Setting parameter failed: mode must be one of lqr, pid, "
                                  "got 'bang_bang'\n"), cli.describe(refused)
        assert _remote_value(test_node, 'mode').string_value == 'pid'

        gain = cli.run_ros2(['param', 'set', NODE, 'gain', '1.25'], ros_env)
        assert gain.stdout == 'Set parameter successful\n', cli.describe(gain)
        got = cli.run_ros2(['param', 'get', NODE, 'gain'], ros_env)
        assert got.stdout == 'Double value is: 1.25\n', cli.describe(got)

        listed = cli.run_ros2(['param', 'list', NODE], ros_env)
        assert listed.stdout.splitlines()[:4] == [
            '  gain', '  limits.lower', '  limits.upper', '  mode'], cli.describe(listed)
        described = cli.run_ros2(['param', 'describe', NODE, 'gain'], ros_env)
        assert described.stdout == ('Parameter name: gain\n  Type: double\n'
                                    '  Description: a gain\n  Constraints:\n'
                                    '    Min value: 0.0\n    Max value: 10.0\n'), \
            cli.describe(described)
        assert proc.poll() is None, proc.output()

    quick = dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='1.0')
    missing = cli.run_ros2(['param', 'get', '/no_such_node', 'mode'], quick)
    assert (missing.returncode, missing.stderr) == (1, 'Node not found\n'), cli.describe(missing)
