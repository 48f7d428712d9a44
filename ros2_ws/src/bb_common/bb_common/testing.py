"""Helpers for tests that talk to a real ROS 2 graph (package node tests and integration tests).

- :func:`allocate_domain` gives a ``ROS_DOMAIN_ID`` that no other test on this machine holds
  (a lock file per id), so concurrent test runs never hear each other;
- :func:`graph_env` is the environment a node process gets: that domain, discovery on
  ``LOCALHOST``, the workspace's Fast DDS profile (docs/discovery.md);
- :func:`start_node` / :class:`NodeProcess` run an executable from the ament index like
  ``ros2 run`` does, in its own process group, and always stop it (SIGINT, then SIGKILL);
- :func:`wait_for` waits for a condition with a deadline while spinning an rclpy executor.

No fixed sleeps: everything waits for a condition and fails with what it saw at the deadline.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Callable, Iterator, Sequence

from bb_common.graph_env import (  # noqa: F401 - re-exported for the tests
    DDS_PROFILE_VARIABLE, dds_profile_env, find_executable)

# Domain ids that are safe for Fast DDS on Linux (ports stay below the ephemeral range).
DOMAIN_IDS = tuple(range(1, 102))
LOCK_DIR = os.path.join(tempfile.gettempdir(), 'balancebot-domains')


class DomainLease:
    """A ROS_DOMAIN_ID held exclusively (machine-wide) until :meth:`release`."""

    def __init__(self, domain_id: int, fd: int):
        self.domain_id = domain_id
        self._fd = fd

    def release(self) -> None:
        if self._fd >= 0:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = -1


def allocate_domain() -> DomainLease:
    """Take the first ROS_DOMAIN_ID that no other live process on this machine holds."""
    os.makedirs(LOCK_DIR, exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)  # spread concurrent runs over the range
    for i in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(start + i) % len(DOMAIN_IDS)]
        fd = os.open(os.path.join(LOCK_DIR, f'{domain_id}.lock'), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return DomainLease(domain_id, fd)
    raise RuntimeError('no free ROS_DOMAIN_ID between 1 and 101 on this machine')


def graph_env(domain_id: int, extra: dict | None = None) -> dict:
    """The environment of a process in the test graph: own domain, discovery on loopback only,
    the workspace's Fast DDS profile (not a user's; ``BB_DDS_PROFILE=off`` runs without)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env.pop(DDS_PROFILE_VARIABLE, None)
    env = dds_profile_env(env)
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    if extra:
        env.update(extra)
    return env


class NodeProcess:
    """A node (or any command) running in its own process group, output captured to a file."""

    def __init__(self, cmd: Sequence[str], env: dict, name: str | None = None):
        self.cmd = list(cmd)
        self.name = name or os.path.basename(self.cmd[0])
        self._log = tempfile.NamedTemporaryFile(
            prefix=f'bb-{self.name}-', suffix='.log', delete=False)
        self.log_path = self._log.name
        self.proc = subprocess.Popen(
            self.cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)

    def output(self) -> str:
        """Everything the process printed so far (also after :meth:`stop`)."""
        if not self._log.closed:
            self._log.flush()
        with open(self.log_path, encoding='utf-8', errors='replace') as f:
            return f.read()

    def poll(self):
        return self.proc.poll()

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT the process group (as Ctrl-C does), then SIGKILL it after ``timeout``."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=timeout)
        # Children that outlived the leader (same group) go too.
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self._log.close()
        return self.proc.returncode


def node_command(package: str, executable: str, *args: str,
                 params: dict | None = None, params_files: Sequence[str] = (),
                 remaps: dict | None = None) -> list[str]:
    """The command line ``ros2 run package executable args --ros-args ...`` would run."""
    cmd = [find_executable(package, executable), *args]
    ros_args: list[str] = []
    for path in params_files:
        ros_args += ['--params-file', path]
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        ros_args += ['-p', f'{key}:={value}']
    for src, dst in (remaps or {}).items():
        ros_args += ['-r', f'{src}:={dst}']
    if ros_args:
        cmd += ['--ros-args', *ros_args]
    return cmd


@contextlib.contextmanager
def start_node(package: str, executable: str, env: dict, *args: str, **kwargs) -> Iterator[NodeProcess]:
    """Run a node like ``ros2 run`` for the duration of a ``with`` block."""
    proc = NodeProcess(node_command(package, executable, *args, **kwargs), env, name=executable)
    try:
        yield proc
    finally:
        proc.stop()


@contextlib.contextmanager
def start_process(cmd: Sequence[str], env: dict, name: str | None = None) -> Iterator[NodeProcess]:
    """Run any command (a script, ``python -m ...``) for the duration of a ``with`` block."""
    proc = NodeProcess(cmd, env, name=name)
    try:
        yield proc
    finally:
        proc.stop()


def wait_for(predicate: Callable[[], bool], timeout: float, executor=None,
             describe: Callable[[], str] | None = None, period: float = 0.02,
             processes: Sequence[NodeProcess] = ()) -> None:
    """Spin ``executor`` until ``predicate()`` is true; raise AssertionError at the deadline.

    Fails early, with its output, if one of ``processes`` exits meanwhile.
    """
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return
        for p in processes:
            if p.poll() is not None:
                raise AssertionError(
                    f'{p.name} exited with {p.poll()} while waiting; output:\n{p.output()[-3000:]}')
        if time.monotonic() > deadline:
            what = describe() if describe else ''
            raise AssertionError(f'condition not met within {timeout:.1f} s. {what}')
        if executor is not None:
            executor.spin_once(timeout_sec=period)
        else:
            time.sleep(period)


def python_command(*args: str) -> list[str]:
    """``python`` of this test run with ``args`` (for scripts and ``-m`` modules)."""
    return [sys.executable, *args]


def set_parameter(node, executor, target: str, name: str, value,
                  processes: Sequence[NodeProcess] = ()):
    """``ros2 param set target name value`` from the test node: the SetParameters result.

    The type follows the Python value (rclpy's ``Parameter``: int -> INTEGER, float -> DOUBLE,
    a list of floats -> DOUBLE_ARRAY, ...).
    """
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    client = node.create_client(SetParameters, f'{target}/set_parameters')
    try:
        wait_for(client.service_is_ready, 10.0, executor, processes=processes)
        request = SetParameters.Request(parameters=[Parameter(name, value=value)
                                                    .to_parameter_msg()])
        future = client.call_async(request)
        wait_for(future.done, 10.0, executor, processes=processes)
        return future.result().results[0]
    finally:
        node.destroy_client(client)
