"""Introspection commands yield the CPU to the graph (nice +10, SCHED_IDLE); ``ros2 run`` does not."""

import os
import shutil
import subprocess
import sys
import time

import pytest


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


@pytest.mark.skipif(not os.path.isdir('/proc/self'), reason='reads /proc')
def test_the_ros2_command_itself_runs_lowered(ros_env):
    """The installed ``ros2`` command, waiting in ``topic echo``: its nice value from /proc,
    and every thread of it (rclpy's and the DDS participant's) in SCHED_IDLE."""
    ros2 = shutil.which('ros2')
    env = dict(ros_env)
    env.pop('BB_ROS2_NICE', None)
    env.pop('BB_ROS2_IDLE', None)
    proc = subprocess.Popen([ros2, 'topic', 'echo', '/bb_priority_probe', 'std_msgs/msg/String'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20.0
        seen = _proc_nice(proc.pid)
        while seen == os.nice(0) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)    # until the command has started (it lowers itself first thing)
            seen = _proc_nice(proc.pid)
        assert seen == min(os.nice(0) + 10, 19)
        tasks = f'/proc/{proc.pid}/task'
        while len(os.listdir(tasks)) < 4 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)    # until the participant's threads run
        policies = {int(t): os.sched_getscheduler(int(t)) for t in os.listdir(tasks)}
        assert len(policies) >= 4 and set(policies.values()) == {IDLE}, policies
    finally:
        proc.kill()
        proc.wait(timeout=10)
