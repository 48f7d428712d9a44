"""The real node graph in lockstep, started process by process, heard by a recorder node.

Used by the simulation-speed benchmark (sim seconds per wall second of the whole graph) and by
``tests/test_batch_vs_graph.py`` (the same scenario on the batch path must give the same
``/tilt`` sequence and final state).

Start order: imu, encoders, estimator, controller first; once they are all in the graph, the
sim (``lockstep: true``, ``duration``); or, with ``sim_first``, the sim first and the nodes
while it waits. Either way the first sample(s) may be published before DDS has matched every
subscription and be lost to some nodes; ``lockstep_timeout`` is set long so that the sim waits
for the matching, and which sample each node first received is found afterwards from what the
nodes published (``tests/test_batch_vs_graph.py``). ``heard_span`` runs the sim until stopped
and ends once the recorder has heard ``duration`` of sim time (the speed benchmark).
"""

from __future__ import annotations

import contextlib
import time

from bb_common.quaternion import has_orientation

LOCKSTEP_TIMEOUT = 3.0   # s wall: the sim's wait for the first answer (covers DDS matching)
NODE_NAMES = ('imu', 'encoders', 'tilt_estimator', 'balance_controller')


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Recorder:
    """A node in the bench process that records what the graph publishes."""

    def __init__(self, context, full: bool):
        from rclpy.node import Node
        from rclpy.qos import (HistoryPolicy, QoSProfile, ReliabilityPolicy,
                               DurabilityPolicy)
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64, Float64MultiArray, String
        from bb_common.node_runtime import make_executor
        self.node = Node('bench_recorder', context=context)
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                              history=HistoryPolicy.KEEP_LAST)
        self.clock = []              # (wall monotonic, sim ns)
        self.tilt = []               # /tilt values (no stamp on Float64)
        self.est_stamps = []         # /imu/data stamps of the estimates (not "no estimate")
        self.raw = []                # /imu/data_raw: (stamp ns, gyro xyz, accel xyz)
        self.sim_tilt = []
        self.sim_joint = []          # (stamp ns, positions, velocities)
        self.pwm = []
        self.status = {}
        n = self.node
        n.create_subscription(Clock, '/clock', self._on_clock, reliable)
        if full:
            n.create_subscription(Float64, '/tilt', lambda m: self.tilt.append(m.data), deep)
            n.create_subscription(Imu, '/imu/data', self._on_estimate, deep)
            n.create_subscription(Imu, '/imu/data_raw', self._on_raw, deep)
            n.create_subscription(Float64, '/sim/tilt',
                                  lambda m: self.sim_tilt.append(m.data), deep)
            n.create_subscription(JointState, '/sim/joint_states', self._on_joints, deep)
            n.create_subscription(Float64MultiArray, '/wheel_pwm',
                                  lambda m: self.pwm.append(tuple(m.data)), reliable)
        for topic in ('/sim/status', '/balance_controller/status'):
            n.create_subscription(String, topic,
                                  lambda m, topic=topic: self.status.__setitem__(topic, m.data),
                                  10)
        self.executor = make_executor(context)
        self.executor.add_node(self.node)

    def _on_clock(self, msg) -> None:
        self.clock.append((time.monotonic(), msg.clock.sec * 1_000_000_000 + msg.clock.nanosec))

    def _on_estimate(self, msg) -> None:
        if has_orientation(msg):
            self.est_stamps.append(_stamp(msg))

    def _on_raw(self, msg) -> None:
        g, a = msg.angular_velocity, msg.linear_acceleration
        self.raw.append((_stamp(msg), (g.x, g.y, g.z), (a.x, a.y, a.z)))

    def _on_joints(self, msg) -> None:
        self.sim_joint.append((_stamp(msg), tuple(msg.position), tuple(msg.velocity)))

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (rem := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(rem, 0.05))

    def nodes_present(self, names) -> bool:
        present = set(self.node.get_node_names())
        return all(n in present for n in names)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.remove_node(self.node)
            self.executor.shutdown()
        self.node.destroy_node()


def _lockstep_commands(duration, estimator, controller, seed, initial_tilt, sensor_rate,
                       physics_rate, sim_params, sim_first, lockstep_timeout, estimator_params,
                       heard_span, composed, intra_process=True):
    """The command lines of :func:`run_lockstep`'s graph: ({role: cmd}, the sim's cmd);
    ``composed``: one container under the sim's role instead of the four node processes."""
    from bb_bringup import graph_testing as bbt
    from bb_description.robot_params import default_path
    from bb_bringup.bench.latency import ESTIMATORS, CONTROLLERS, _find_encoder_package

    robot = default_path()
    common = dict(params={'use_sim_time': True}, params_files=[robot])
    cmds = {
        'imu': bbt.node_command('bb_imu', 'imu_node', params={'use_sim_time': True, 'seed': seed},
                                params_files=[robot]),
        'encoders': bbt.node_command(_find_encoder_package(), 'encoder_node', **common),
        'estimator': bbt.node_command('bb_kalman', ESTIMATORS[estimator],
                                      params={'use_sim_time': True, **(estimator_params or {})},
                                      params_files=[robot]),
        'controller': bbt.node_command('bb_control', CONTROLLERS[controller], **common),
    }
    # heard_span: the sim runs until stopped, and the run ends once the recorder has heard
    # ``duration`` of sim time (so a recorder that matched late still hears all of it)
    sp = {'use_sim_time': False, 'lockstep': True, 'seed': seed,
          'duration': 0.0 if heard_span else float(duration),
          'initial_tilt': float(initial_tilt), 'sensor_rate': float(sensor_rate),
          'physics_rate': float(physics_rate), 'lockstep_timeout': float(lockstep_timeout)}
    sp.update(sim_params or {})
    sim_cmd = bbt.node_command('bb_sim', 'sim_node', params=sp, params_files=[robot])
    if composed:   # one process, under the sim's role: its exit is the sim's
        if sim_first:
            raise ValueError('sim_first needs the sim in a process of its own')
        cmds = {'sim': _container_command(estimator, controller, seed, estimator_params, sp,
                                          robot, intra_process)}
    return cmds, sim_cmd


def _lockstep_output(rec, procs) -> dict:
    """What :func:`run_lockstep` returns, from its recorder and node processes."""
    import json
    out = {'clock': rec.clock, 'tilt': rec.tilt, 'est_stamps': rec.est_stamps,
           'raw': rec.raw,
           'sim_tilt': rec.sim_tilt, 'sim_joint': rec.sim_joint, 'pwm': rec.pwm}
    st = {k: json.loads(v) for k, v in rec.status.items()}
    out['status'] = st
    if len(rec.clock) >= 2:
        # speed over the run after the first answered sample (the start waits for DDS)
        c = rec.clock
        i0 = 1 if len(c) > 2 else 0
        wall = c[-1][0] - c[i0][0]
        span = (c[-1][1] - c[i0][1]) * 1e-9
        out.update(wall=wall, sim_span=span, rtf=span / wall if wall > 0 else float('nan'))
    out['logs'] = {role: p.output()[-3000:] for role, p in procs.items()}
    return out


def run_lockstep(domain_id: int, duration: float, estimator: str = 'kalman',
                 controller: str = 'lqr', seed: int = 0, initial_tilt: float = 0.0,
                 sensor_rate: float = 200.0, physics_rate: float = 1000.0,
                 executor: str = 'events', full: bool = False, sim_params: dict | None = None,
                 sim_first: bool = False, lockstep_timeout: float = LOCKSTEP_TIMEOUT,
                 estimator_params: dict | None = None, heard_span: bool = False,
                 composed: bool = False, timeout: float = 120.0, progress=print,
                 intra_process: bool = True) -> dict:
    """Run the graph in lockstep for ``duration`` sim seconds; returns what was recorded.

    Keys: ``rtf`` (sim s per wall s between the first and the last /clock), ``wall``,
    ``sim_span``, the recorder's lists (``tilt``, ``est_stamps``, ``sim_tilt``, ``sim_joint``,
    ``pwm``, ``clock``) when ``full``, and the last ``/sim/status`` and controller status.
    ``composed``: the same nodes and parameters in one component container (bb_bringup.container);
    ``intra_process`` False: with ``--no-intra-process``.
    """
    import rclpy
    from rclpy.context import Context
    from bb_bringup import graph_testing as bbt

    env = bbt.graph_env(domain_id, {'BB_EXECUTOR': executor})
    cmds, sim_cmd = _lockstep_commands(
        duration, estimator, controller, seed, initial_tilt, sensor_rate, physics_rate,
        sim_params, sim_first, lockstep_timeout, estimator_params, heard_span, composed,
        intra_process)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    procs = {}
    rec = None
    try:
        rec = Recorder(ctx, full)
        deadline = time.monotonic() + timeout
        if sim_first:
            # The sim's first sample goes out before anyone listens; the sim then waits
            # lockstep_timeout for an answer, while the other nodes start and match.
            procs['sim'] = bbt.NodeProcess(sim_cmd, env, name='graph-sim')
            while not rec.clock:
                _check(procs, deadline, 'the sim did not start')
                rec.spin_for(0.05)
        for role, cmd in cmds.items():
            procs[role] = bbt.NodeProcess(cmd, env, name=f'graph-{role}')
        while not rec.nodes_present(NODE_NAMES):
            _check(procs, deadline, 'nodes did not appear')
            rec.spin_for(0.05)
        if not sim_first and not composed:
            procs['sim'] = bbt.NodeProcess(sim_cmd, env, name='graph-sim')
        end_ns = int(round(duration * 1e9))
        while not rec.clock or (rec.clock[-1][1] - (rec.clock[0][1] if heard_span else 0)
                                < end_ns):
            if procs['sim'].poll() is not None:
                break
            _check(procs, deadline, f'sim time did not reach {duration} s')
            rec.spin_for(0.05)
        rec.spin_for(0.3)   # the last messages
        return _lockstep_output(rec, procs)
    finally:
        if rec is not None:
            rec.close()
        for p in procs.values():
            p.stop()
        ctx.try_shutdown()


def _container_command(estimator, controller, seed, estimator_params, sp, robot,
                       intra_process=True) -> list:
    """The container running the nodes of ``cmds`` and the sim with their parameters."""
    from bb_bringup import container
    from bb_bringup.bench.latency import ESTIMATORS, CONTROLLERS, _find_encoder_package
    components = [f'{pkg}/{exe}' for pkg, exe in (
        ('bb_imu', 'imu_node'), (_find_encoder_package(), 'encoder_node'),
        ('bb_kalman', ESTIMATORS[estimator]), ('bb_control', CONTROLLERS[controller]),
        ('bb_sim', 'sim_node'))]
    sim_time = {'use_sim_time': True}
    params = {'imu': {**sim_time, 'seed': seed}, 'encoders': sim_time,
              'tilt_estimator': {**sim_time, **(estimator_params or {})},
              'balance_controller': sim_time, 'sim': sp}
    return container.command(components, params, [robot], intra_process=intra_process)


def _check(procs, deadline, what) -> None:
    for role, p in procs.items():
        if p.poll() is not None and (role != 'sim' or p.poll() != 0):
            raise RuntimeError(f'{role} exited with {p.poll()}:\n{p.output()[-2000:]}')
    if time.monotonic() > deadline:
        logs = '\n'.join(f'--- {r}:\n{p.output()[-1500:]}' for r, p in procs.items())
        raise RuntimeError(f'lockstep graph: {what} in time\n{logs}')
