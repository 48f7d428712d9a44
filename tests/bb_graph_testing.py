"""Helpers for tests that talk to a real ROS 2 graph (node tests and integration tests).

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

# The launcher's helpers (scripts/bb_launch, stdlib only): one ament-index lookup for both.
_SCRIPTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'scripts')
if _SCRIPTS not in sys.path:
    sys.path.append(_SCRIPTS)

from bb_launch.processes import (  # noqa: E402,F401 - re-exported for the tests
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


@contextlib.contextmanager
def busy_core(cores: int = 1) -> Iterator[list]:
    """Keep ``cores`` CPU cores busy (a spinning process each) for the ``with`` block.

    The load generator of the live tests and benchmarks: what "one core kept busy" means.
    """
    procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                              stdin=subprocess.DEVNULL, start_new_session=True)
             for _ in range(cores)]
    try:
        yield procs
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                p.kill()
            p.wait(timeout=10)


# The README's recipe, word for word (README.md, "A ROS 2 shell"; test_live checks the text).
README_NODES = (('bb_imu', 'imu_node'), ('bb_imu', 'encoder_node'),
                ('bb_kalman', 'kalman_node'), ('bb_control', 'lqr_node'))
README_SIM = ('bb_sim', 'sim_node', '--ros-args', '-p', 'use_sim_time:=true',
              '-p', 'initial_tilt:=0.1')
FALL_ANGLE = 0.785


def run_readme_recipe(domain_id: int, up_for: float = 5.0, timeout: float = 60.0,
                      extra_env: dict | None = None) -> dict:
    """Run the README's shell recipe live (the ``ros2`` command, the sim last, real time).

    Waits until the sim says it released the body, then for ``up_for`` sim seconds, while
    listening to /sim/tilt; stops everything. Returns ``released_at`` (sim s, None if never),
    ``peak`` (largest |tilt| after the release, rad), ``stayed_up``, ``status`` (the last
    /sim/status) and the nodes' ``logs``.
    """
    import json
    import shutil

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import Float64, String

    ros2 = shutil.which('ros2')
    if not ros2:
        raise FileNotFoundError('the ros2 command is not on PATH (source scripts/env.sh)')
    env = graph_env(domain_id, extra_env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = Node('bb_readme_probe', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    tilts, status = [], []
    node.create_subscription(Float64, '/sim/tilt', lambda m: tilts.append(m.data),
                             qos_profile_sensor_data)
    node.create_subscription(String, '/sim/status',
                             lambda m: status.append(json.loads(m.data)), 10)
    procs = [NodeProcess([ros2, 'run', *exe, '--ros-args', '-p', 'use_sim_time:=true'], env,
                         name=exe[1]) for exe in README_NODES]
    procs.append(NodeProcess([ros2, 'run', *README_SIM], env, name='sim_node'))
    out = {'released_at': None, 'peak': None, 'stayed_up': False}
    try:
        try:
            wait_for(lambda: bool(status) and status[-1].get('released_at') is not None,
                     timeout, executor, processes=procs,
                     describe=lambda: f'last /sim/status {status[-1:]}')
        except AssertionError as exc:
            out['error'] = str(exc)
            return out
        t_release = out['released_at'] = status[-1]['released_at']
        n0 = len(tilts)

        def done():
            return status[-1]['sim_time'] >= t_release + up_for or (
                len(tilts) > n0 and max(abs(t) for t in tilts[n0:]) >= FALL_ANGLE)
        try:
            wait_for(done, timeout, executor, processes=procs,
                     describe=lambda: f'status {status[-1]}')
        except AssertionError as exc:
            out['error'] = str(exc)
        after = tilts[n0:]
        out['peak'] = max((abs(t) for t in after), default=None)
        out['stayed_up'] = bool(after) and out['peak'] < FALL_ANGLE and 'error' not in out
        return out
    finally:
        out['status'] = status[-1] if status else None
        for p in reversed(procs):
            p.stop()
        out['logs'] = {p.name: p.output()[-1500:] for p in procs}
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        ctx.try_shutdown()
