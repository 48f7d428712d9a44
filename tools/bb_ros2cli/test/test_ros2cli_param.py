"""``ros2 param list|get|set|describe`` on a live node through its parameter services."""

from bb_common import testing as bbt
from bb_ros2cli import daemon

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


def test_param_set_changes_live_node_and_refusal_prints_reason(ros_env, test_node, cli):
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


DUMP = """\
/bb_cli_param_node:
  ros__parameters:
    gain: 0.785
    limits:
      lower: -1.0
      upper: 1.0
    mode: lqr
    start_type_description_service: true
    use_sim_time: false

"""


def test_param_dump_load_and_list_of_all_nodes(ros_env, test_node, tmp_path, cli):
    with cli.start_param_node(ros_env) as proc:
        dumped = cli.run_ros2(['param', 'dump', NODE], ros_env)
        # ros2param's YAML: nested by '.', keys sorted, then the blank line of print().
        assert (dumped.returncode, dumped.stdout) == (0, DUMP), cli.describe(dumped)

        good = tmp_path / 'good.yaml'
        good.write_text(DUMP.replace('gain: 0.785', 'gain: 2.5').replace('upper: 1.0',
                                                                          'upper: 3.0'))
        loaded = cli.run_ros2(['param', 'load', NODE, str(good)], ros_env)
        assert loaded.returncode == 0, cli.describe(loaded)
        assert loaded.stdout.splitlines() == [
            'Set parameter gain successful', 'Set parameter limits.lower successful',
            'Set parameter limits.upper successful', 'Set parameter mode successful',
            'Set parameter use_sim_time successful'], cli.describe(loaded)
        assert loaded.stderr == ('Set parameter start_type_description_service failed: '
                                 'Trying to set a read-only parameter: '
                                 'start_type_description_service.\n'), cli.describe(loaded)
        assert _remote_value(test_node, 'gain').double_value == 2.5
        assert _remote_value(test_node, 'limits.upper').double_value == 3.0

        # A refused value is reported on stderr; the others are still set (as ros2cli).
        refused = tmp_path / 'refused.yaml'
        refused.write_text(f'{NODE}:\n  ros__parameters:\n    mode: bang\n    gain: 1.5\n')
        partly = cli.run_ros2(['param', 'load', NODE, str(refused)], ros_env)
        assert partly.stdout == 'Set parameter gain successful\n', cli.describe(partly)
        assert partly.stderr == ("Set parameter mode failed: mode must be one of lqr, pid, "
                                 "got 'bang'\n"), cli.describe(partly)
        assert _remote_value(test_node, 'mode').string_value == 'lqr'

        # Files that cannot be read change nothing: error on stderr, exit 1.
        broken = tmp_path / 'broken.yaml'
        broken.write_text(f'{NODE}:\n  gain: 9.0\n')
        for path, error in ((tmp_path / 'missing.yaml', 'No such file or directory'),
                            (broken, 'YAML file is not a valid ROS parameter file')):
            bad = cli.run_ros2(['param', 'load', NODE, str(path)], ros_env)
            assert (bad.returncode, bad.stdout) == (1, ''), cli.describe(bad)
            assert error in bad.stderr, cli.describe(bad)
        assert _remote_value(test_node, 'gain').double_value == 1.5

        # Every node's parameters; this test's own probe node does not spin while the command
        # runs, so its services time out (reported on stderr) and the list goes on.
        everything = cli.run_ros2(['param', 'list'], ros_env, timeout=60)
        assert everything.returncode == 0, cli.describe(everything)
        assert "Exception while calling service of node '/bb_test_probe'" in \
            everything.stderr, cli.describe(everything)
        assert everything.stdout.splitlines() == [
            f'{NODE}:', '  gain', '  limits.lower', '  limits.upper', '  mode',
            '  start_type_description_service', '  use_sim_time'], cli.describe(everything)
        assert proc.poll() is None, proc.output()

    quick = dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='1.0')
    for verb in (['dump', '/no_such_node'], ['load', '/no_such_node', str(good)]):
        missing = cli.run_ros2(['param', *verb], quick)
        assert (missing.returncode, missing.stderr) == (1, 'Node not found\n'), \
            cli.describe(missing)


def test_param_calls_go_through_a_running_daemon_and_no_daemon_bypasses_it(ros_env, test_node,
                                                                           cli):
    """With a daemon up the command makes no participant of its own: the daemon's node calls
    the parameter service (its ``service_calls`` count grows); ``--no-daemon`` calls it
    itself. Both print the same."""
    with cli.start_param_node(ros_env):
        daemon.spawn(ros_env, timeout=20.0)
        bbt.wait_for(lambda: cli.run_ros2(['param', 'get', NODE, 'mode'], ros_env).stdout
                     == 'String value is: lqr\n', 30.0)
        before = daemon.status(ros_env)['service_calls']
        assert before >= 1
        got = cli.run_ros2(['param', 'set', NODE, 'gain', '2.5'], ros_env)
        assert (got.returncode, got.stdout) == (0, 'Set parameter successful\n'), cli.describe(got)
        assert _remote_value(test_node, 'gain').double_value == 2.5
        assert daemon.status(ros_env)['service_calls'] == before + 1

        refused = cli.run_ros2(['param', 'set', NODE, 'gain', '-1.0'], ros_env)
        assert refused.stdout == '' and refused.stderr.startswith('Setting parameter failed'), \
            cli.describe(refused)
        assert _remote_value(test_node, 'gain').double_value == 2.5

        direct = cli.run_ros2(['param', 'get', '--no-daemon', NODE, 'gain'], ros_env)
        assert (direct.returncode, direct.stdout) == (0, 'Double value is: 2.5\n'), \
            cli.describe(direct)
        assert daemon.status(ros_env)['service_calls'] == before + 2    # the refusal only

        absent = [cli.run_ros2(['param', 'get', *flag, NODE, 'no_such_parameter'], ros_env)
                  for flag in ((), ('--no-daemon',))]
        assert [(a.returncode, a.stdout, a.stderr) for a in absent] == \
            [(1, '', 'Parameter not set\n')] * 2, [cli.describe(a) for a in absent]
