"""Helpers for integration tests and benchmarks that run the whole graph.

Everything of :mod:`bb_common.testing` (domains, node processes, ``wait_for``), plus the load
generator (:func:`busy_core`) and the README's shell recipe run live (:func:`run_readme_recipe`).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from typing import Iterator

from bb_common.testing import (  # noqa: F401 - re-exported for the tests
    DDS_PROFILE_VARIABLE, DomainLease, NodeProcess, allocate_domain, dds_profile_env,
    find_executable, graph_env, node_command, python_command, set_parameter, start_node,
    start_process, wait_for)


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
