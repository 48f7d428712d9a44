"""``ros2 service list|type|find|call`` against a live node (ros2service's texts, Jazzy)."""

from bb_common import testing as bbt

NODE = '/bb_cli_param_node'
PARAM_SERVICES = ['describe_parameters', 'get_parameter_types', 'get_parameters',
                  'get_type_description', 'list_parameters', 'set_parameters',
                  'set_parameters_atomically']


def test_service_verbs(ros_env, cli):
    with cli.start_param_node(ros_env) as proc:
        bbt.wait_for(lambda: '/bb_cli_reset' in cli.run_ros2(['service', 'list'],
                                                             ros_env).stdout.splitlines(),
                     30.0, processes=[proc])
        listed = cli.run_ros2(['service', 'list', '-t'], ros_env)
        typed = cli.run_ros2(['service', 'type', '/bb_cli_reset'], ros_env)
        found = cli.run_ros2(['service', 'find', 'std_srvs/srv/Trigger'], ros_env)
        count = cli.run_ros2(['service', 'find', '-c', 'rcl_interfaces/srv/GetParameters'],
                             ros_env)
        call = cli.run_ros2(['service', 'call', '/bb_cli_reset', 'std_srvs/srv/Trigger'],
                            ros_env)
        again = cli.run_ros2(['service', 'call', '/bb_cli_reset', 'std_srvs/Trigger', '{}'],
                             ros_env)
        unknown = cli.run_ros2(['service', 'type', '/bb_absent'],
                               dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='1'))
        bad_type = cli.run_ros2(['service', 'call', '/bb_cli_reset', 'std_srvs/srv/Nope'],
                                ros_env)
        not_service = cli.run_ros2(['service', 'call', '/bb_cli_reset', 'std_msgs/msg/Float64'],
                                   ros_env)
        bad_field = cli.run_ros2(['service', 'call', '/bb_cli_reset', 'std_srvs/srv/Trigger',
                                  '{nope: 1}'], ros_env)
        final = cli.run_ros2(['service', 'call', '/bb_cli_reset', 'std_srvs/srv/Trigger'],
                             ros_env)
    assert listed.stdout.splitlines() == (
        [f'{NODE}/{s} [{t}]' for s, t in zip(PARAM_SERVICES, [
            'rcl_interfaces/srv/DescribeParameters', 'rcl_interfaces/srv/GetParameterTypes',
            'rcl_interfaces/srv/GetParameters',
            'type_description_interfaces/srv/GetTypeDescription',
            'rcl_interfaces/srv/ListParameters', 'rcl_interfaces/srv/SetParameters',
            'rcl_interfaces/srv/SetParametersAtomically'])]
        + ['/bb_cli_reset [std_srvs/srv/Trigger]']), cli.describe(listed)
    assert (typed.returncode, typed.stdout) == (0, 'std_srvs/srv/Trigger\n'), cli.describe(typed)
    assert found.stdout == '/bb_cli_reset\n', cli.describe(found)
    assert count.stdout == '1\n', cli.describe(count)
    # The request and response reprs, each followed by a blank line; "waiting for service"
    # first when the command's own node has not discovered the server yet (as ros2cli).
    body = ('requester: making request: std_srvs.srv.Trigger_Request()\n\n'
            "response:\nstd_srvs.srv.Trigger_Response(success=True, message='reset {}')\n\n")
    assert call.returncode == 0, cli.describe(call)
    assert call.stdout.replace('waiting for service to become available...\n', '') == \
        body.format(1), cli.describe(call)
    assert again.stdout.replace('waiting for service to become available...\n', '') == \
        body.format(2), cli.describe(again)
    # As ros2cli: an unknown service's type is exit status 1 and no output.
    assert (unknown.returncode, unknown.stdout) == (1, ''), cli.describe(unknown)
    assert (bad_type.returncode, bad_type.stdout, bad_type.stderr) == (
        1, '', 'The passed service type is invalid\n'), cli.describe(bad_type)
    assert (not_service.returncode, not_service.stderr) == (
        1, 'The passed type is not a service\n'), cli.describe(not_service)
    assert bad_field.returncode == 1, cli.describe(bad_field)
    assert bad_field.stderr.startswith('Failed to populate field: '), cli.describe(bad_field)
    # None of the refused calls reached the server: the next call is the third.
    assert "message='reset 3'" in final.stdout, cli.describe(final)
