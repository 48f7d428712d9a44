"""``ros2 interface list|show|package|packages`` (ros2interface's texts, Jazzy).

Expected texts are written from the .srv/.msg files the wheels install and ros2interface's rules:
nested types expanded one tab deeper, comments of the top level only unless --all-comments,
--no-comments drops comment lines and blank lines.
"""

import os
import re


def test_interface_packages_package_and_list(cli):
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


def test_interface_show_expands_nested_types_and_comment_options(cli):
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


# -- byte for byte, Jazzy's rules (ros2interface/verb/show.py of the jazzy branch) ------------
# Jazzy's ``show`` prints each line of the file as it is (rstripped); a field whose type is a
# message is followed by that message's lines one tab deeper, without its comments and blank
# lines unless --all-comments; --no-comments drops blank and comment lines everywhere and cuts
# a trailing comment at ``text.find(comment) - 1``, where ``comment`` is rosidl_adapter's
# (dedented) text: the cut falls one character before the comment, so the ``#`` stays
# (``bool success   #``), and a bare ``#`` line, whose comment is empty, is printed.
# ros2cli's own tests match these lines as substrings, so they do not show the ``#``.

def _share(pkg):
    from ament_index_python import get_package_share_directory
    return get_package_share_directory(pkg)


def _file_lines(pkg, kind, name):
    with open(os.path.join(_share(pkg), kind, f'{name}.{kind}')) as f:
        return [line.rstrip() for line in f]


HEADER_NESTED = ('std_msgs/Header header\n\tbuiltin_interfaces/Time stamp\n\t\tint32 sec\n'
                 '\t\tuint32 nanosec\n\tstring frame_id\n')
QUATERNION_NESTED = ('geometry_msgs/Quaternion orientation\n\tfloat64 x 0\n\tfloat64 y 0\n'
                     '\tfloat64 z 0\n\tfloat64 w 1\n')


def _vector3(name):
    return f'geometry_msgs/Vector3 {name}\n\tfloat64 x\n\tfloat64 y\n\tfloat64 z\n'


def test_show_imu_byte_for_byte_default_and_no_comments(cli):
    env = dict(os.environ)
    imu = _file_lines('sensor_msgs', 'msg', 'Imu')
    blank = imu.index('')   # the file's comment block ends at its first blank line
    comment_block = '\n'.join(imu[:blank + 1]) + '\n'
    assert comment_block.startswith('# This is a message to hold data from an IMU')
    default = cli.run_ros2(['interface', 'show', 'sensor_msgs/msg/Imu'], env)
    assert (default.returncode, default.stderr) == (0, ''), cli.describe(default)
    assert default.stdout == comment_block + HEADER_NESTED + '\n' + QUATERNION_NESTED + (
        'float64[9] orientation_covariance # Row major about x, y, z axes\n\n'
    ) + _vector3('angular_velocity') + (
        'float64[9] angular_velocity_covariance # Row major about x, y, z axes\n\n'
    ) + _vector3('linear_acceleration') + (
        'float64[9] linear_acceleration_covariance # Row major x, y z\n'), default.stdout

    bare = sum(1 for line in imu[:blank] if line == '#')   # three bare '#' lines in Jazzy's
    quiet = cli.run_ros2(['interface', 'show', 'sensor_msgs/msg/Imu', '--no-comments'], env)
    assert quiet.returncode == 0, cli.describe(quiet)
    assert quiet.stdout == '#\n' * bare + HEADER_NESTED + QUATERNION_NESTED + (
        'float64[9] orientation_covariance #\n') + _vector3('angular_velocity') + (
        'float64[9] angular_velocity_covariance #\n') + _vector3('linear_acceleration') + (
        'float64[9] linear_acceleration_covariance #\n'), quiet.stdout
    assert bare == 3


def test_show_trigger_and_pose_stamped_byte_for_byte_in_every_comment_mode(cli):
    env = dict(os.environ)
    trigger = ('---\nbool success   # indicate successful run of triggered service\n'
               'string message # informational, e.g. for error messages\n')
    for options, expected in (([], trigger), (['--all-comments'], trigger),
                              (['--no-comments'], '---\nbool success   #\nstring message #\n')):
        out = cli.run_ros2(['interface', 'show', 'std_srvs/srv/Trigger', *options], env)
        assert (out.returncode, out.stdout) == (0, expected), cli.describe(out)

    time_all = ('\t\t# This message communicates ROS Time defined here:\n'
                '\t\t# https://design.ros2.org/articles/clock_and_time.html\n\n'
                '\t\t# The seconds component, valid over all int32 values.\n\t\tint32 sec\n\n'
                '\t\t# The nanoseconds component, valid in the range [0, 1e9), to be added to '
                'the seconds component.\n'   # the file's trailing space is rstripped
                '\t\t# e.g.\n'
                '\t\t# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n'
                '\t\t# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n'
                '\t\tuint32 nanosec\n')
    header_all = ('std_msgs/Header header\n'
                  '\t# Standard metadata for higher-level stamped data types.\n'
                  '\t# This is generally used to communicate timestamped data\n'
                  '\t# in a particular coordinate frame.\n\n'
                  '\t# Two-integer timestamp that is expressed as seconds and nanoseconds.\n'
                  '\tbuiltin_interfaces/Time stamp\n' + time_all + '\n'
                  '\t# Transform frame with which this data is associated.\n'
                  '\tstring frame_id\n')
    pose_all = ('Pose pose\n'
                '\t# A representation of pose in free space, composed of position and '
                'orientation.\n\n'
                '\tPoint position\n\t\t# This contains the position of a point in free space\n'
                '\t\tfloat64 x\n\t\tfloat64 y\n\t\tfloat64 z\n'
                '\tQuaternion orientation\n'
                '\t\t# This represents an orientation in free space in quaternion form.\n\n'
                '\t\tfloat64 x 0\n\t\tfloat64 y 0\n\t\tfloat64 z 0\n\t\tfloat64 w 1\n')
    out = cli.run_ros2(['interface', 'show', 'geometry_msgs/msg/PoseStamped', '--all-comments'],
                       env)
    assert (out.returncode, out.stdout) == (
        0, '# A Pose with reference coordinate frame and timestamp\n\n' + header_all + pose_all
    ), cli.describe(out)
    out = cli.run_ros2(['interface', 'show', 'geometry_msgs/msg/PoseStamped'], env)
    assert out.stdout == ('# A Pose with reference coordinate frame and timestamp\n\n'
                          + HEADER_NESTED + 'Pose pose\n\tPoint position\n\t\tfloat64 x\n'
                          '\t\tfloat64 y\n\t\tfloat64 z\n\tQuaternion orientation\n'
                          '\t\tfloat64 x 0\n\t\tfloat64 y 0\n\t\tfloat64 z 0\n\t\tfloat64 w 1\n'
                          ), cli.describe(out)
    both = cli.run_ros2(['interface', 'show', 'std_msgs/msg/Header', '--all-comments',
                         '--no-comments'], env)
    assert both.returncode == 2 and 'not allowed with argument' in both.stderr, \
        cli.describe(both)


def _show(identifier, **options) -> str:
    import contextlib
    import io

    from bb_ros2cli import interface
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        interface.show_interface(identifier, **options)
    return out.getvalue()


def _top_level(text):
    return [line for line in text.splitlines() if not line.startswith('\t')]


_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _nested(pkg, line):
    """(pkg, Name) of a line's field type if it is a message, else None (a second, plain
    reading of the .msg grammar: 'Type name', 'pkg/Type[] name', constants 'int8 A=1')."""
    words = line.split('#')[0].split()
    if len(words) < 2 or line.startswith((' ', '\t')) or line == '---':
        return None
    base = words[0].split('[')[0].split('<=')[0]
    if base in _PRIMITIVES:
        return None
    return tuple(base.split('/')) if '/' in base else (pkg, base)


def _expanded(pkg, lines, depth=0):
    """--all-comments from the files alone: each line as it is, each message field followed
    by its type's file one tab deeper (a blank line stays empty)."""
    out = []
    for line in lines:
        out.append('\t' * depth + line if line else '')
        nested = _nested(pkg, line)
        if nested:
            out += _expanded(nested[0], _file_lines(nested[0], 'msg', nested[1]), depth + 1)
    return out


def test_show_rules_hold_for_every_message_of_the_common_packages():
    """For each message and service of the packages the graph uses: the default output's top
    level is the file itself; --all-comments expands each nested type as its own file, one tab
    deeper; --no-comments keeps the field and constant lines in order, no blank line, no
    comment line but an empty or indented one (as Jazzy's)."""
    from bb_ros2cli import interface
    packages = ['builtin_interfaces', 'diagnostic_msgs', 'geometry_msgs', 'rosgraph_msgs',
                'sensor_msgs', 'std_msgs', 'std_srvs']
    checked = 0
    for kind, get in (('msg', interface.get_message_interfaces),
                      ('srv', interface.get_service_interfaces)):
        for pkg, names in get(packages).items():
            for name in sorted(names):   # 'msg/Imu'
                identifier = f'{pkg}/{name}'
                lines = _file_lines(pkg, kind, name.split('/')[1])
                default = _show(identifier)
                assert _top_level(default) == lines, identifier
                every = _show(identifier, show_nested_comments=True)
                assert every.splitlines() == _expanded(pkg, lines), identifier
                quiet = _show(identifier, show_comments=False).splitlines()
                assert '' not in quiet, identifier
                # comment lines left: empty comments ('#'s, or a unit '[...]' alone, which
                # rosidl_adapter takes out) and indented ones (which it gives to no element):
                # Jazzy's show sees no comment in such a line, so it prints it
                for line in quiet:
                    text = line.lstrip('\t')
                    assert not text.startswith('#') or text.startswith(' ') or re.fullmatch(
                        r'#+\s*(\[[^,\]]+\])?\s*', text), (identifier, line)
                fields = [line.split('#')[0].strip() for line in lines
                          if line.split('#')[0].strip()]
                assert [line.split('#')[0].strip() for line in quiet if not line.startswith('\t')
                        and line.split('#')[0].strip()] == fields, identifier
                checked += 1
    assert checked > 100, checked


def test_show_all_comments_nests_each_file_verbatim():
    """--all-comments: every nested block is its type's file, rstripped, one tab deeper (blank
    lines stay blank, without the tab)."""
    every = _show('sensor_msgs/msg/JointState', show_nested_comments=True).splitlines()
    start = every.index('std_msgs/Header header') + 1
    block = []
    for line in every[start:]:
        if line and not line.startswith('\t'):
            break
        block.append(line[1:] if line else line)
    header = _file_lines('std_msgs', 'msg', 'Header')
    time_lines = ['\t' + line if line else line for line in _file_lines(
        'builtin_interfaces', 'msg', 'Time')]
    stamp = header.index('builtin_interfaces/Time stamp') + 1
    expected = header[:stamp] + time_lines + header[stamp:]
    assert block[:len(expected)] == expected, block
