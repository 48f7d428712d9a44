"""``ros2 pkg`` and ``ros2 run`` through the ament index (no DDS)."""

import os
import stat
import sys


def test_pkg_executables_bb_control(cli):
    result = cli.run_ros2(['pkg', 'executables', 'bb_control'], dict(os.environ))
    assert result.returncode == 0, cli.describe(result)
    assert result.stdout == 'bb_control lqr_node\nbb_control pid_node\n', cli.describe(result)


def test_pkg_list_contains_project_packages(cli):
    result = cli.run_ros2(['pkg', 'list'], dict(os.environ))
    names = result.stdout.splitlines()
    assert names == sorted(names)
    assert {'bb_sim', 'bb_imu', 'bb_kalman', 'bb_control', 'std_msgs'} <= set(names), names


def test_run_unknown_package_lists_packages(cli):
    result = cli.run_ros2(['run', 'no_such_pkg', 'lqr_node'], dict(os.environ))
    assert result.returncode == 1, cli.describe(result)
    first, *rest = result.stderr.splitlines()
    assert first == "Package 'no_such_pkg' not found"
    assert 'bb_control' in ''.join(rest) and 'bb_sim' in ''.join(rest), cli.describe(result)


def test_run_unknown_executable_lists_executables(cli):
    result = cli.run_ros2(['run', 'bb_control', 'no_such_node'], dict(os.environ))
    assert result.returncode == 1, cli.describe(result)
    assert result.stderr.splitlines() == [
        'No executable found', 'Executables of bb_control: lqr_node, pid_node']


def test_run_passes_arguments_and_exit_status_through(tmp_path, cli):
    # A package of our own in a prefix of its own, found through AMENT_PREFIX_PATH.
    index = tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'bb_fake').write_text('')
    exe = tmp_path / 'lib' / 'bb_fake' / 'show_args'
    exe.parent.mkdir(parents=True)
    exe.write_text(f'#!{sys.executable}\nimport sys\nprint(sys.argv[1:])\nsys.exit(3)\n')
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = f"{tmp_path}{os.pathsep}{env.get('AMENT_PREFIX_PATH', '')}"
    result = cli.run_ros2(['run', 'bb_fake', 'show_args', 'x', '--ros-args', '-p', 'mode:=pid',
                           '-r', '/a:=/b', '--params-file', 'p.yaml'], env)
    assert result.returncode == 3, cli.describe(result)
    assert result.stdout == ("['x', '--ros-args', '-p', 'mode:=pid', '-r', '/a:=/b', "
                             "'--params-file', 'p.yaml']\n"), cli.describe(result)
