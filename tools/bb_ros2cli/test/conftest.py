"""Fixtures and helpers of the ros2 command's tests.

- ``cli``: the helpers below (run ``ros2`` as a subprocess, start the fixture nodes of
  ``bb_cli_fixture_node.py``, the five-process fixture graph, output without middleware noise);
- ``ros_env``: the DDS fixture of ``bb_common.pytest_plugin`` (own ROS_DOMAIN_ID, loopback
  discovery) plus, at the end of the test, the shutdown of the daemon of that environment
  (which any graph verb starts on first use, as ros2cli does) and a check that its process is
  gone, so that no ``ros2`` daemon outlives the test that caused it.

``bench_cli_daemon.py`` (a script beside this file) imports the same helpers from here.
"""

import contextlib
import os
import re
import shutil
import subprocess
import sys
import types

import pytest

from bb_common import testing as bbt

HERE = os.path.dirname(os.path.abspath(__file__))
FIXTURE = os.path.join(HERE, 'bb_cli_fixture_node.py')


def ros2_executable() -> str:
    """The ``ros2`` console script of this venv (the project's, or the real ros2cli)."""
    candidate = os.path.join(os.path.dirname(sys.executable), 'ros2')
    if os.path.isfile(candidate) and os.access(candidate, os.X_OK):
        return candidate
    found = shutil.which('ros2')
    assert found, 'no ros2 command: run scripts/setup.sh (it installs tools/bb_ros2cli)'
    return found


# Fast DDS's own log lines (e.g. "RTPS_TRANSPORT_SHM Error ... open_and_lock_file failed" when
# another process on this shared machine left a shared-memory port locked): middleware noise,
# not the command's output, so the comparisons leave them out.
_FASTDDS_LOG = re.compile(r'^(\x1b\[[0-9;]*m)*\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+ '
                          r'(\x1b\[[0-9;]*m)*\[(\x1b\[[0-9;]*m)*RTPS_.*\n?', re.MULTILINE)


def without_middleware_log(text: str) -> str:
    return _FASTDDS_LOG.sub('', text)


def run_ros2(args, env, timeout=20.0) -> subprocess.CompletedProcess:
    result = subprocess.run([ros2_executable(), *args], env=env, capture_output=True,
                            text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    result.stdout = without_middleware_log(result.stdout)
    result.stderr = without_middleware_log(result.stderr)
    return result


def start_ros2(args, env, name='ros2'):
    """``ros2 ARGS`` in its own process group for a ``with`` block (stdout+stderr to a file)."""
    return bbt.start_process([ros2_executable(), *args], env, name=name)


def start_talker(env, topic, type_name, values, rate_hz, reliability='reliable'):
    return bbt.start_process(bbt.python_command(FIXTURE, 'talker', topic, type_name, values,
                                                str(rate_hz), reliability), env, name='talker')


def start_param_node(env):
    return bbt.start_process(bbt.python_command(FIXTURE, 'params'), env, name='param_node')


# A graph like the robot's: five participants (one process each), four publishing.
GRAPH_TALKERS = (
    ('bb_cli_talker_a', '/bb_a', 'std_msgs/msg/Float64', '{data: 1.0}', 50, 'best_effort'),
    ('bb_cli_talker_b', '/bb_b', 'std_msgs/msg/Float64', '{data: 2.0}', 20, 'reliable'),
    ('bb_cli_talker_c', '/bb_c', 'sensor_msgs/msg/JointState', '{}', 50, 'best_effort'),
    ('bb_cli_talker_d', '/bb_d', 'std_msgs/msg/Float64MultiArray', '{}', 20, 'reliable'))
GRAPH_NODES = sorted(['/bb_cli_param_node'] + ['/' + t[0] for t in GRAPH_TALKERS])
GRAPH_TOPICS = sorted(['/parameter_events', '/rosout'] + [t[1] for t in GRAPH_TALKERS])


@contextlib.contextmanager
def fixture_graph(env, load: bool = False):
    """The five fixture nodes of GRAPH_NODES (each its own process); with ``load``, a process
    that keeps one core busy. Yields the node processes."""
    with contextlib.ExitStack() as stack:
        if load:
            stack.enter_context(bbt.start_process(
                bbt.python_command('-c', 'while True: pass'), env, name='load'))
        procs = [stack.enter_context(start_param_node(env))]
        for name, topic, type_name, values, rate, reliability in GRAPH_TALKERS:
            procs.append(stack.enter_context(bbt.start_process(bbt.python_command(
                FIXTURE, 'talker', topic, type_name, values, str(rate), reliability,
                '--ros-args', '-r', f'__node:={name}'), env, name=name)))
        yield procs


def describe(result: subprocess.CompletedProcess) -> str:
    return (f'exit {result.returncode}\n--- stdout ---\n{result.stdout}\n'
            f'--- stderr ---\n{result.stderr}')


def log_text(proc) -> str:
    """Everything a process printed (also after it was stopped)."""
    with open(proc.log_path, encoding='utf-8', errors='replace') as f:
        return without_middleware_log(f.read())


def stop_daemon(env) -> None:
    """Stop the ros2 daemon of ``env``'s graph if one runs; fail if its process survives."""
    import signal

    from bb_ros2cli import daemon
    state = daemon.status(env)
    if state is None:
        return
    try:
        daemon.shutdown(env, timeout=15.0)
    finally:
        if daemon.process_alive(state['pid']):  # did not obey: do not leave it behind
            os.kill(state['pid'], signal.SIGKILL)
            raise AssertionError(f"the ros2 daemon (pid {state['pid']}) ignored its shutdown")


HELPERS = types.SimpleNamespace(**{name: globals()[name] for name in (
    'FIXTURE', 'GRAPH_NODES', 'GRAPH_TALKERS', 'GRAPH_TOPICS', 'describe', 'fixture_graph',
    'log_text', 'ros2_executable', 'run_ros2', 'start_param_node', 'start_ros2',
    'start_talker', 'stop_daemon', 'without_middleware_log')})


@pytest.fixture
def cli():
    """The helpers of this file: ``cli.run_ros2(args, env)``, ``cli.start_talker(...)``, ..."""
    return HELPERS


@pytest.fixture
def ros_env(ros_domain):
    env = bbt.graph_env(ros_domain)
    try:
        yield env
    finally:
        stop_daemon(env)
