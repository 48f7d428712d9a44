"""The workspace is valid ament_python packages with the dependency directions of
docs/architecture.md, and set-up keeps DDS on this machine."""

import configparser
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(ROOT, 'ros2_ws', 'src')
PACKAGES = ['bb_bringup', 'bb_common', 'bb_control', 'bb_description', 'bb_hardware', 'bb_imu',
            'bb_kalman', 'bb_sim']
NODE_PACKAGES = ['bb_control', 'bb_hardware', 'bb_imu', 'bb_kalman', 'bb_sim']   # run nodes, ship their defaults
# What runs on a real robot must not need the simulator (and so pybullet).
NO_SIM = ['bb_common', 'bb_control', 'bb_description', 'bb_hardware', 'bb_imu', 'bb_kalman']
EMAIL = re.compile(r'^[^@\s]+@[^@\s]+\.[a-z]{2,}$')


def test_colcon_lists_the_packages_as_ament_python():
    colcon = shutil.which('colcon')
    assert colcon, 'colcon not on PATH (run through scripts/test.sh)'
    out = subprocess.run([colcon, '--log-base', os.devnull, 'list', '--base-paths', SRC], capture_output=True, text=True,
                         check=True).stdout
    found = {line.split('\t')[0]: line.split('\t')[-1] for line in out.splitlines() if line}
    assert found == {p: '(ros.ament_python)' for p in PACKAGES}, out


@pytest.mark.parametrize('pkg', PACKAGES)
def test_package_manifest_and_setup_files(pkg):
    root = ET.parse(os.path.join(SRC, pkg, 'package.xml')).getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == pkg
    maintainer = root.find('maintainer')
    assert maintainer is not None and EMAIL.match(maintainer.get('email', '')), \
        'colcon silently treats a package with an invalid maintainer e-mail as plain Python'
    assert root.findtext('export/build_type') == 'ament_python'
    assert [d.text for d in root.findall('exec_depend')].count('rclpy') == (pkg != 'bb_description')
    assert os.path.isfile(os.path.join(SRC, pkg, 'resource', pkg))
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(SRC, pkg, 'setup.cfg'))
    assert cfg['develop']['script_dir'] == f'$base/lib/{pkg}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'
    if pkg in NODE_PACKAGES or pkg == 'bb_description':
        assert os.listdir(os.path.join(SRC, pkg, 'config')), f'{pkg} ships no config/*.yaml'


@pytest.mark.parametrize('pkg', NO_SIM)
def test_robot_side_packages_do_not_depend_on_the_simulator(pkg):
    root = ET.parse(os.path.join(SRC, pkg, 'package.xml')).getroot()
    deps = {d.text for tag in ('depend', 'exec_depend', 'build_depend', 'test_depend')
            for d in root.findall(tag)}
    assert not deps & {'bb_sim', 'bb_bringup', 'python3-pybullet'}, deps
    sources = subprocess.run(['grep', '-rlE', r'^\s*(from|import) (bb_sim|bb_bringup|pybullet)\b',
                              os.path.join(SRC, pkg)], capture_output=True, text=True).stdout
    assert not sources, f'{pkg} imports the simulator: {sources}'


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_workspace_package_a_package_imports_is_declared(pkg):
    """An undeclared import is a dependency colcon does not know (and a cycle it would refuse)."""
    root = ET.parse(os.path.join(SRC, pkg, 'package.xml')).getroot()
    declared = {d.text for d in root.findall('exec_depend')} | {pkg}
    found = subprocess.run(['grep', '-rhoE', r'^\s*(from|import) bb_[a-z0-9_]+',
                            os.path.join(SRC, pkg, pkg)], capture_output=True, text=True).stdout
    # workspace packages only (the pip-installed ros2 tool, bb_ros2cli, is not one)
    imported = {line.split()[1] for line in found.splitlines() if line.strip()} & set(PACKAGES)
    assert imported <= declared, f'{pkg} imports {sorted(imported - declared)} without declaring it'


def test_the_ros2_tool_imports_no_workspace_package():
    """tools/bb_ros2cli is the home of msgdefs and bagfile, which bb_bringup imports; it must
    not import the workspace back (the ros2 command works without the workspace)."""
    tool = os.path.join(ROOT, 'tools', 'bb_ros2cli', 'bb_ros2cli')
    found = subprocess.run(['grep', '-rnE', r'^\s*(from|import) bb_[a-z0-9_]+', tool],
                           capture_output=True, text=True).stdout
    imported = {re.search(r'(?:from|import) (bb_[a-z0-9_]+)', line).group(1): line
                for line in found.splitlines()}
    assert os.path.isdir(tool) and not set(imported) & set(PACKAGES), imported


def test_env_script_keeps_discovery_on_localhost_unless_chosen():
    script = os.path.join(ROOT, 'scripts', 'env.sh')
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    out = subprocess.run(['bash', '-c', f'source {script} && echo $ROS_AUTOMATIC_DISCOVERY_RANGE'],
                         env=env, capture_output=True, text=True, check=True).stdout
    assert out.strip() == 'LOCALHOST'
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    out = subprocess.run(['bash', '-c', f'source {script} && echo $ROS_AUTOMATIC_DISCOVERY_RANGE'],
                         env=env, capture_output=True, text=True, check=True).stdout
    assert out.strip() == 'SUBNET'


def test_setup_is_idempotent():
    """A second set-up installs and builds nothing."""
    out = subprocess.run([os.path.join(ROOT, 'scripts', 'setup.sh')], capture_output=True,
                         text=True, check=True)
    assert 'dependencies up to date' in out.stderr and 'workspace up to date' in out.stderr, \
        out.stderr


def _python_files(*tops, tests: bool):
    """Repository-relative paths of the .py files under ``tops`` (tests or non-test code)."""
    skip = {'build', 'install', 'log', '.venv', '.git', '__pycache__'}
    for top in tops:
        for dirpath, dirnames, filenames in os.walk(os.path.join(ROOT, top)):
            dirnames[:] = sorted(d for d in dirnames if d not in skip)
            rel = os.path.relpath(dirpath, ROOT)
            in_tests = rel == 'tests' or rel.startswith('tests' + os.sep) or \
                os.sep + 'test' in os.sep + rel
            for name in sorted(filenames):
                if name.endswith('.py') and in_tests == tests:
                    yield os.path.join(rel, name)


def _tree(path):
    import ast
    with open(os.path.join(ROOT, path), encoding='utf-8') as f:
        return ast.parse(f.read(), filename=path)


def test_nothing_puts_a_directory_on_sys_path():
    """Scripts and tests import the installed packages (docs/architecture.md); pytest runs with
    --import-mode=importlib, test helpers are fixtures in a conftest.py."""
    import ast
    found = []
    for tests in (False, True):
        for path in _python_files('ros2_ws/src', 'scripts', 'tests', 'tools', tests=tests):
            for node in ast.walk(_tree(path)):
                if isinstance(node, ast.Attribute) and node.attr == 'path' and \
                        isinstance(node.value, ast.Name) and node.value.id == 'sys':
                    found.append(f'{path}:{node.lineno}')
    assert not found, f'sys.path used at {found}'


@pytest.mark.parametrize('pkg', PACKAGES)
def test_package_tests_run_alone(pkg):
    """``colcon test --packages-select PKG`` runs pytest in the package: its own pytest.ini makes
    the package the rootdir (nothing of the repository's conftest or pytest.ini applies), and
    its tests import only the package and what package.xml declares."""
    cfg = configparser.ConfigParser()
    assert cfg.read(os.path.join(SRC, pkg, 'pytest.ini')), f'{pkg} has no pytest.ini'
    addopts = cfg['pytest']['addopts'].split()
    assert '--import-mode=importlib' in addopts
    root = ET.parse(os.path.join(SRC, pkg, 'package.xml')).getroot()
    declared = {d.text for tag in ('depend', 'exec_depend', 'test_depend')
                for d in root.findall(tag)} | {pkg}
    # the DDS fixtures (ros_env, test_node, ...) come from bb_common, so only where it is declared
    assert ('bb_common.pytest_plugin' in addopts) == ('bb_common' in declared), addopts
    found = subprocess.run(['grep', '-rhoE', r'^\s*(from|import) bb_[a-z0-9_]+',
                            os.path.join(SRC, pkg, 'test')], capture_output=True, text=True).stdout
    imported = {line.split()[1] for line in found.splitlines() if line.strip()}
    assert imported <= declared | {'bb_ros2cli'}, \
        f'{pkg} tests import {sorted(imported - declared)} without declaring it'
    assert not os.path.exists(os.path.join(ROOT, 'conftest.py')), \
        'a conftest.py at the root would be what package tests silently rely on'


# Functions longer than MAX_FUNCTION_LINES allowed for a while (none now). Shrink only: an entry
# whose function got short (or went) fails below.
MAX_FUNCTION_LINES = 80
LONG_FUNCTIONS_BEING_SPLIT: set = set()


def test_no_function_is_longer_than_80_lines():
    """Non-test code reads in screens: a function over 80 lines (docstring included) is split."""
    import ast
    long = set()
    for path in _python_files('ros2_ws/src', 'scripts', 'tools', tests=False):
        for node in ast.walk(_tree(path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.add((path.replace(os.sep, '/'), node.name, lines))
    new = sorted(f'{p}: {name} ({n} lines)' for p, name, n in long
                 if (p, name) not in LONG_FUNCTIONS_BEING_SPLIT)
    assert not new, f'functions over {MAX_FUNCTION_LINES} lines: {new}'
    done = LONG_FUNCTIONS_BEING_SPLIT - {(p, name) for p, name, _ in long}
    assert not done, f'short now, take them off LONG_FUNCTIONS_BEING_SPLIT: {sorted(done)}'
