"""Where the real ros2cli is importable, the project's ros2 hands over to it entirely."""

import os
import sys


def test_real_ros2cli_is_used_when_importable(tmp_path, cli):
    fake = tmp_path / 'ros2cli'
    fake.mkdir()
    (fake / '__init__.py').write_text('')
    (fake / 'cli.py').write_text(
        'import sys\n'
        'def main(*, script_name="ros2", argv=None, description=None, extension=None):\n'
        '    print("real ros2cli", sys.argv[1:])\n'
        '    return 7\n')
    env = dict(os.environ)
    env['PYTHONPATH'] = f"{tmp_path}{os.pathsep}{env.get('PYTHONPATH', '')}"
    result = cli.run_ros2(['pkg', 'list'], env)
    assert (result.returncode, result.stdout) == (7, "real ros2cli ['pkg', 'list']\n"), \
        cli.describe(result)
