"""Introspection commands yield the CPU to the graph (nice +10, SCHED_IDLE, a session of their own
whose scheduling group has the same nice value); ``ros2 run`` does not."""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from bb_ros2cli import daemon, priority


def _nice_after(argv, env_extra=None):
    code = ('import os, sys; from bb_ros2cli.cli import lower_priority; '
            f'print(lower_priority({argv!r}), os.nice(0), os.sched_getscheduler(0))')
    env = {k: v for k, v in os.environ.items() if k != 'BB_ROS2_NICE'}
    env.update(env_extra or {})
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    return int(out[0]), int(out[1]), int(out[2])


IDLE, NORMAL = os.SCHED_IDLE, os.SCHED_OTHER


def test_introspection_commands_are_lowered_and_run_is_not():
    base = os.nice(0)
    for argv in (['topic', 'list'], ['param', 'set', '/n', 'x', '1'], ['node', 'info', '/n'],
                 ['--no-daemon', 'node', 'list']):
        assert _nice_after(argv) == (10, min(base + 10, 19), IDLE), argv
    for argv in (['run', 'bb_imu', 'imu_node'], ['bag', 'play', 'x'], []):
        assert _nice_after(argv) == (0, base, NORMAL), argv


def test_switched_off_or_chosen_by_the_variable():
    base = os.nice(0)
    assert _nice_after(['topic', 'list'], {'BB_ROS2_NICE': '0'}) == (0, base, NORMAL)
    assert _nice_after(['topic', 'list'], {'BB_ROS2_NICE': '5'}) == (5, min(base + 5, 19), IDLE)
    assert _nice_after(['topic', 'list'], {'BB_ROS2_IDLE': '0'}) == (10, min(base + 10, 19),
                                                                    NORMAL)


def _proc_nice(pid: int) -> int:
    with open(f'/proc/{pid}/stat') as f:
        return int(f.read().rsplit(')', 1)[1].split()[16])


def _children(pid: int) -> list[int]:
    """Child processes of ``pid`` but the ``ros2`` daemon (which a graph verb starts)."""
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    if int(f.read().rsplit(')', 1)[1].split()[1]) != pid:
                        continue
                with open(f'/proc/{entry}/cmdline', 'rb') as f:
                    if b'bb_ros2cli.daemon' not in f.read():
                        found.append(int(entry))
            except (OSError, ValueError, IndexError):
                pass
    return found


def _until(condition, proc, seconds=20.0, what=''):
    deadline = time.monotonic() + seconds
    while True:
        value = condition()
        if value:
            return value
        assert proc.poll() is None, f'the command ended ({proc.returncode}) before {what}'
        assert time.monotonic() < deadline, f'no {what} within {seconds} s'
        time.sleep(0.05)


def _echo(ros_env, **extra):
    env = {k: v for k, v in ros_env.items() if k not in ('BB_ROS2_NICE', 'BB_ROS2_IDLE')}
    env.update(extra)
    return subprocess.Popen([shutil.which('ros2'), 'topic', 'echo', '/bb_priority_probe',
                             'std_msgs/msg/String'], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


needs_groups = pytest.mark.skipif(not priority.autogroups_on(),
                                  reason='the kernel does not group sessions (sched_autogroup)')


@pytest.mark.skipif(not os.path.isdir('/proc/self'), reason='reads /proc')
@needs_groups
def test_the_ros2_command_runs_lowered_in_a_session_of_its_own(ros_env):
    """The installed ``ros2`` command, waiting in ``topic echo``: the process the shell started
    stays in the shell's session and waits; its child, which runs the command, leads a session
    whose group has its nice value, +10, every thread of it (rclpy's and the DDS
    participant's) in SCHED_IDLE."""
    proc = _echo(ros_env)
    try:
        child = _until(lambda: _children(proc.pid), proc, what='child')[0]
        _until(lambda: daemon.is_running(ros_env), proc, what='daemon')   # the echo's verb runs
        assert os.getsid(proc.pid) == os.getsid(0)          # Ctrl-C of the shell reaches it
        assert os.getsid(child) == child
        assert priority.session_group_nice(child) == _proc_nice(child)
        assert priority.session_group_nice(proc.pid) == priority.session_group_nice()
        assert _proc_nice(child) == min(os.nice(0) + 10, 19)
        tasks = f'/proc/{child}/task'
        _until(lambda: len(os.listdir(tasks)) >= 4, proc, what="the participant's threads")
        policies = {int(t): os.sched_getscheduler(int(t)) for t in os.listdir(tasks)}
        assert set(policies.values()) == {IDLE}, policies
    finally:
        proc.kill()
        proc.wait(timeout=10)


@needs_groups
def test_signals_reach_the_command_and_its_status_comes_back(ros_env):
    """SIGINT to the process the shell started ends the command quietly with 0 (ros2cli's
    Ctrl-C); a kill -9 of it takes the command along; a failing command's status comes back."""
    proc = _echo(ros_env)
    child = _until(lambda: _children(proc.pid), proc, what='child')[0]
    _until(lambda: daemon.is_running(ros_env), proc, what='daemon')   # the echo's verb runs
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 0, proc.stderr.read()
    assert not _alive(child)
    proc = _echo(ros_env)
    child = _until(lambda: _children(proc.pid), proc, what='child')[0]
    proc.kill()
    proc.wait(timeout=10)
    deadline = time.monotonic() + 20
    while _alive(child):
        assert time.monotonic() < deadline, 'the command outlived a kill -9 of its parent'
        time.sleep(0.05)
    bad = subprocess.run([shutil.which('ros2'), 'param', 'get', '/bb_no_such_node', 'x'],
                         env=dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='0.5'),
                         capture_output=True, text=True, timeout=30)
    assert bad.returncode == 1 and 'not found' in bad.stdout + bad.stderr, bad


def _cmdline(pid: int) -> str:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode(errors='replace')
    except OSError:
        return '?'


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def test_no_session_of_its_own_when_switched_off_or_not_lowered(ros_env):
    """``BB_ROS2_SESSION=0`` keeps the shell's session (and ``BB_ROS2_NICE=0`` all of it): the
    command, echoing through the daemon (the command forks first thing, long before that), has
    no child and is in the shell's session."""
    daemon.spawn(ros_env, timeout=20.0)
    for extra in ({'BB_ROS2_SESSION': '0'}, {'BB_ROS2_NICE': '0'}):
        before = daemon.status(ros_env)['streams']
        proc = _echo(ros_env, **extra)
        try:
            _until(lambda: daemon.status(ros_env)['streams'] > before, proc,
                   what="the daemon's stream")
            children = {c: _cmdline(c) for c in _children(proc.pid)}
            assert children == {} and os.getsid(proc.pid) == os.getsid(0), (extra, children)
        finally:
            proc.kill()
            proc.wait(timeout=10)
