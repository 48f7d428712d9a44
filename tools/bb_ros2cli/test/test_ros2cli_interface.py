"""``ros2 interface list|show|package|packages`` (ros2interface's texts, Jazzy).

Expected texts are written from the .srv/.msg files the wheels install and ros2interface's rules:
nested types expanded one tab deeper, comments of the top level only unless --all-comments,
--no-comments drops comment lines and blank lines.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bb_cli_testing as cli  # noqa: E402


def test_interface_packages_package_and_list():
    env = dict(os.environ)
    packages = cli.run_ros2(['interface', 'packages'], env).stdout.splitlines()
    assert packages == sorted(packages) and {'std_msgs', 'std_srvs', 'sensor_msgs'} <= set(packages)
    srv_packages = cli.run_ros2(['interface', 'packages', '-s'], env).stdout.splitlines()
    assert 'std_srvs' in srv_packages and 'std_msgs' not in srv_packages

    package = cli.run_ros2(['interface', 'package', 'std_srvs'], env)
    assert (package.returncode, package.stdout) == (
        0, 'std_srvs/srv/Empty\nstd_srvs/srv/SetBool\nstd_srvs/srv/Trigger\n'), \
        cli.describe(package)
    only_msgs = cli.run_ros2(['interface', 'package', '-m', 'std_srvs'], env)
    assert (only_msgs.returncode, only_msgs.stdout) == (0, ''), cli.describe(only_msgs)
    unknown = cli.run_ros2(['interface', 'package', 'bb_no_such_package'], env)
    assert (unknown.returncode, unknown.stdout, unknown.stderr) == (
        1, '', "Unknown package 'bb_no_such_package'\n"), cli.describe(unknown)

    listed = cli.run_ros2(['interface', 'list'], env).stdout.splitlines()
    assert listed[0] == 'Messages:' and '    std_msgs/msg/Float64' in listed
    services = listed.index('Services:')
    actions = listed.index('Actions:')
    assert '    std_srvs/srv/Trigger' in listed[services:actions]
    assert '    std_msgs/msg/Float64' not in listed[services:]
    only_srvs = cli.run_ros2(['interface', 'list', '-s'], env).stdout.splitlines()
    assert only_srvs == listed[services:actions]


def test_interface_show_expands_nested_types_and_comment_options():
    env = dict(os.environ)
    trigger = cli.run_ros2(['interface', 'show', 'std_srvs/srv/Trigger'], env)
    assert (trigger.returncode, trigger.stdout) == (0, """\
---
bool success   # indicate successful run of triggered service
string message # informational, e.g. for error messages
"""), cli.describe(trigger)

    header = cli.run_ros2(['interface', 'show', 'std_msgs/msg/Header', '--no-comments'], env)
    assert header.stdout == ('builtin_interfaces/Time stamp\n\tint32 sec\n\tuint32 nanosec\n'
                             'string frame_id\n'), cli.describe(header)
    joint = cli.run_ros2(['interface', 'show', 'sensor_msgs/msg/JointState'], env).stdout
    # The top level's comments, the nested Header's and Time's fields without theirs.
    assert joint.startswith('# This is a message that holds data to describe the state')
    assert ('std_msgs/Header header\n\tbuiltin_interfaces/Time stamp\n\t\tint32 sec\n'
            '\t\tuint32 nanosec\n\tstring frame_id\n\nstring[] name\n') in joint, joint
    nested = cli.run_ros2(['interface', 'show', 'sensor_msgs/msg/JointState', '--all-comments'],
                          env).stdout
    assert '\t# Standard metadata for higher-level stamped data types.\n' in nested, nested

    piped = cli.run_ros2(['interface', 'show', '-'], env)  # stdin is not a pipe with data
    assert piped.returncode == 2, cli.describe(piped)
    for name, error in (('std_msgs/msg/Nope', "Could not find the interface '"),
                        ('bb_no_such_package/msg/X', "Unknown package 'bb_no_such_package'"),
                        ('std_msgs/Float64', "Invalid name 'std_msgs/Float64'. Expected three "
                                             "parts separated by '/'")):
        bad = cli.run_ros2(['interface', 'show', name], env)
        assert (bad.returncode, bad.stdout) == (1, ''), cli.describe(bad)
        assert bad.stderr.startswith(error), cli.describe(bad)
