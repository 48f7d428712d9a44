"""Loop latency, missed samples and CPU in real time: the graph beside bare relays.

The simulator's role is played by :class:`StandInSim`, a node in the bench process with the
sim's topics, QoS and message contents (``/clock``, ``/sim/joint_states``, ``/sim/imu``,
``/sim/tilt`` out, ``/wheel_pwm`` in). It paces samples to the wall clock at the sensor rate and
records, per sample k, the monotonic time just before its sensor messages are published and the
time the first ``/wheel_pwm`` arrives after that. The answer to sample k is that first message
if it arrives before sample k+1 is published; otherwise sample k is *missed* (the issue's
definition: no answer before the next sample). Between samples the stand-in steps a plant for
one sensor period with the newest duty (a zero-order hold, like lockstep), so the 2 cores carry
the physics load as well.

The same stand-in drives either the real nodes (imu_node, encoder_node, an estimator node, a
controller node, one process each) or the bare relays of :mod:`bb_bringup.bench.relay` (same topology,
QoS, executor, use_sim_time); CPU per process is taken with psutil over the measured window.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field

from bb_bringup.bench.common import summary

GRAPH_NODES = {
    # role: (package, executable)
    'imu': ('bb_imu', 'imu_node'),
    'encoders': (None, 'encoder_node'),   # bb_sim or bb_imu (contract), found at run time
    'estimator': ('bb_kalman', 'kalman_node'),
    'controller': ('bb_control', 'lqr_node'),
}
ESTIMATORS = {'kalman': 'kalman_node', 'complementary': 'complementary_node'}
CONTROLLERS = {'lqr': 'lqr_node', 'pid': 'pid_node'}


@dataclass
class Frame:
    """What the sim publishes for one sample (ideal sensors, SI units, body frame)."""

    t: float
    tilt: float
    quat_xyzw: tuple = (0.0, 0.0, 0.0, 1.0)
    gyro: tuple = (0.0, 0.0, 0.0)
    accel: tuple = (0.0, 0.0, 9.81)
    joint_pos: tuple = (0.0, 0.0)
    joint_vel: tuple = (0.0, 0.0)


class RestPlant:
    """A robot held upright at rest (used when bb_sim's plant is not available)."""

    def __init__(self, sensor_rate: float, gravity: float = 9.81):
        self.dt = 1.0 / sensor_rate
        self.k = 0
        self.g = gravity

    def frame(self) -> Frame:
        return Frame(t=self.k * self.dt, tilt=0.0, accel=(0.0, 0.0, self.g))

    def step(self, duty_l: float, duty_r: float) -> None:
        self.k += 1


def make_plant(sensor_rate: float, seed: int = 0):
    """bb_sim's PyBullet plant behind the :class:`RestPlant` interface, else a RestPlant."""
    try:
        from bb_bringup.bench.plant_adapter import PlantAdapter
        return PlantAdapter(sensor_rate=sensor_rate, seed=seed)
    except ImportError:
        return RestPlant(sensor_rate)


@dataclass
class LoopRecord:
    rate: float
    pub_ns: list = field(default_factory=list)
    answer_ns: list = field(default_factory=list)   # None = missed
    extra_answers: int = 0                          # /wheel_pwm beyond the first per sample
    late_publish: int = 0                           # samples published > 1 period late
    stamp_pub: dict = field(default_factory=dict)   # stamp [ns] -> publication time [ns]
    exact_ns: list = field(default_factory=list)    # latencies attributed by stamp (relays)

    def latencies_ms(self) -> list:
        return [(a - p) / 1e6 for p, a in zip(self.pub_ns, self.answer_ns) if a is not None]

    def missed(self) -> int:
        return sum(1 for a in self.answer_ns if a is None)

    def result(self) -> dict:
        lat = self.latencies_ms()
        n = len(self.pub_ns)
        out = summary(lat)
        out.update(samples=n, missed=self.missed(),
                   missed_pct=100.0 * self.missed() / n if n else math.nan,
                   extra_answers=self.extra_answers, late_publish=self.late_publish)
        if self.exact_ns:
            exact = summary([x / 1e6 for x in self.exact_ns])
            out['exact'] = exact
            out['answered_exact'] = len(self.exact_ns)
        if n > 1:
            out['achieved_rate'] = (n - 1) / ((self.pub_ns[-1] - self.pub_ns[0]) / 1e9)
        return out


def _stamp_ns(t: float) -> int:
    return int(round(t * 1e9))


class StandInSim:
    """The simulator's role in real time, in this process (see module docstring)."""

    def __init__(self, context, sensor_rate: float, plant=None):
        from rclpy.node import Node
        from rclpy.qos import (HistoryPolicy, QoSProfile, ReliabilityPolicy,
                               qos_profile_sensor_data)
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64, Float64MultiArray, String
        from bb_common.node_runtime import make_executor

        self.rate = float(sensor_rate)
        self.plant = plant or RestPlant(sensor_rate)
        self.node = Node('sim', context=context)
        reliable1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               history=HistoryPolicy.KEEP_LAST)
        sensor = qos_profile_sensor_data
        self.clock_pub = self.node.create_publisher(Clock, '/clock', reliable1)
        self.js_pub = self.node.create_publisher(JointState, '/sim/joint_states', sensor)
        self.imu_pub = self.node.create_publisher(Imu, '/sim/imu', sensor)
        self.tilt_pub = self.node.create_publisher(Float64, '/sim/tilt', sensor)
        self.node.create_subscription(Float64MultiArray, '/wheel_pwm', self._on_pwm, reliable1)
        self._tilt_sub = None
        self.tilt_seen = 0
        self.controller_status = None     # newest /balance_controller/status counters
        self.node.create_subscription(String, '/balance_controller/status',
                                      self._on_status, 10)
        self._msgs = (Clock, Imu, JointState, Float64)
        self.executor = make_executor(context)
        self.executor.add_node(self.node)
        self.duty = (0.0, 0.0)
        self.record: LoopRecord | None = None
        self._current = -1
        self.answers = 0

    # -- callbacks ---------------------------------------------------------------------------
    def _on_pwm(self, msg) -> None:
        now = time.monotonic_ns()
        self.answers += 1
        data = list(msg.data)
        rec = self.record
        if len(data) == 3 and rec is not None:
            # A relay's answer names its sample: exact attribution (baseline only).
            pub = rec.stamp_pub.get(int(data[2]))
            if pub is not None:
                rec.exact_ns.append(now - pub)
            data = data[:2]
        if len(data) == 2 and all(math.isfinite(x) for x in data):
            self.duty = (max(-1.0, min(1.0, data[0])), max(-1.0, min(1.0, data[1])))
        if rec is None or self._current < 0:
            return
        if rec.answer_ns[self._current] is None:
            rec.answer_ns[self._current] = now
        else:
            rec.extra_answers += 1

    def _on_status(self, msg) -> None:
        import json
        with contextlib.suppress(ValueError, KeyError, TypeError):
            self.controller_status = dict(json.loads(msg.data)['counters'])

    def _on_tilt(self, msg) -> None:
        self.tilt_seen += 1

    # -- helpers -----------------------------------------------------------------------------
    def watch_tilt(self, on: bool) -> None:
        """Subscribe to /tilt (to see when the estimator is live), or stop listening."""
        from rclpy.qos import qos_profile_sensor_data
        from std_msgs.msg import Float64
        if on and self._tilt_sub is None:
            self._tilt_sub = self.node.create_subscription(
                Float64, '/tilt', self._on_tilt, qos_profile_sensor_data)
        elif not on and self._tilt_sub is not None:
            self.node.destroy_subscription(self._tilt_sub)
            self._tilt_sub = None

    def connected(self) -> bool:
        """Every sim topic has a subscriber and /wheel_pwm a publisher."""
        n = self.node
        return (self.js_pub.get_subscription_count() > 0
                and self.imu_pub.get_subscription_count() > 0
                and n.count_publishers('/wheel_pwm') > 0)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (rem := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(rem, 0.05))

    def _publish(self, fr: Frame) -> None:
        Clock, Imu, JointState, Float64 = self._msgs
        from builtin_interfaces.msg import Time
        t_ns = _stamp_ns(fr.t)
        stamp = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        self.clock_pub.publish(Clock(clock=stamp))
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = 'base_link'
        js.name = ['left_wheel_joint', 'right_wheel_joint']
        js.position = [float(x) for x in fr.joint_pos]
        js.velocity = [float(x) for x in fr.joint_vel]
        imu = Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = 'imu_link'
        q = imu.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in fr.quat_xyzw)
        w = imu.angular_velocity
        w.x, w.y, w.z = (float(v) for v in fr.gyro)
        a = imu.linear_acceleration
        a.x, a.y, a.z = (float(v) for v in fr.accel)
        self._pre_publish()
        self.js_pub.publish(js)
        self.imu_pub.publish(imu)
        self.tilt_pub.publish(Float64(data=float(fr.tilt)))

    def _pre_publish(self) -> None:
        pass

    # -- the loop ----------------------------------------------------------------------------
    def run(self, seconds: float, record: bool = True) -> LoopRecord:
        """Publish ``seconds * rate`` samples paced to the wall clock and record them.

        ``record`` is only informative (warm-up runs are recorded too, and thrown away).
        """
        period_ns = int(round(1e9 / self.rate))
        n = max(1, int(round(seconds * self.rate)))
        rec = LoopRecord(rate=self.rate)
        self.record = rec
        step_cost_ns = 0
        t0 = time.monotonic_ns() + 2_000_000
        for k in range(n):
            target = t0 + k * period_ns
            while (rem := target - time.monotonic_ns()) > 0:
                self.executor.spin_once(timeout_sec=rem / 1e9)
            fr = self.plant.frame()
            rec.answer_ns.append(None)
            now = time.monotonic_ns()
            if now - target > period_ns:
                rec.late_publish += 1
            rec.pub_ns.append(now)
            self._current = k
            rec.stamp_pub[_stamp_ns(fr.t)] = now
            self._publish(fr)
            # Wait for the answer, but step the plant in time for the next sample.
            step_deadline = target + period_ns - 2 * step_cost_ns - 200_000
            while rec.answer_ns[k] is None and (rem := step_deadline - time.monotonic_ns()) > 0:
                self.executor.spin_once(timeout_sec=rem / 1e9)
            s0 = time.monotonic_ns()
            self.plant.step(*self.duty)
            step_cost_ns = max(step_cost_ns // 2, time.monotonic_ns() - s0)
        # The last sample gets one period to be answered.
        end = t0 + n * period_ns
        while (rem := end - time.monotonic_ns()) > 0:
            self.executor.spin_once(timeout_sec=rem / 1e9)
        self.record = None
        self._current = -1
        return rec

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.remove_node(self.node)
            self.executor.shutdown()
        self.node.destroy_node()


def _cpu_seconds(proc) -> float:
    t = proc.cpu_times()
    total = t.user + t.system
    with contextlib.suppress(Exception):
        for child in proc.children(recursive=True):
            ct = child.cpu_times()
            total += ct.user + ct.system
    return total


def _find_encoder_package() -> str:
    from bb_bringup import graph_testing as bbt
    for pkg in ('bb_imu', 'bb_sim'):
        with contextlib.suppress(FileNotFoundError):
            bbt.find_executable(pkg, 'encoder_node')
            return pkg
    raise FileNotFoundError('encoder_node not found in bb_imu or bb_sim')


def node_commands(kind: str, estimator: str = 'kalman', controller: str = 'lqr',
                  seed: int = 0) -> dict:
    """{role: argv} of the processes of one variant: ``graph`` (real nodes) or ``relay``."""
    import sys
    from bb_bringup import graph_testing as bbt
    from bb_description.robot_params import default_path
    if kind == 'relay':
        relay = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'relay.py')
        return {role: [sys.executable, relay, role, '--ros-args', '-p', 'use_sim_time:=true']
                for role in ('imu', 'encoders', 'estimator', 'controller')}
    if kind != 'graph':
        raise ValueError(f'kind must be graph or relay, got {kind!r}')
    robot = default_path()
    common = dict(params={'use_sim_time': True}, params_files=[robot])
    return {
        'imu': bbt.node_command('bb_imu', 'imu_node', params={'use_sim_time': True, 'seed': seed},
                                params_files=[robot]),
        'encoders': bbt.node_command(_find_encoder_package(), 'encoder_node', **common),
        'estimator': bbt.node_command('bb_kalman', ESTIMATORS[estimator], **common),
        'controller': bbt.node_command('bb_control', CONTROLLERS[controller], **common),
    }


def measure(kind: str, rate: float, seconds: float, domain_id: int, executor: str = 'events',
            estimator: str = 'kalman', controller: str = 'lqr', warmup: float = 1.0,
            connect_timeout: float = 30.0, progress=print) -> dict:
    """Start one variant's processes, drive them in real time, return figures.

    Returns a dict with the latency summary (ms), missed samples, CPU % of one core per
    process (``cpu``) and in total (``cpu_nodes`` without the sim, ``cpu_total`` with it).
    """
    import psutil
    import rclpy
    from rclpy.context import Context
    from bb_bringup import graph_testing as bbt

    env = bbt.graph_env(domain_id, {'BB_EXECUTOR': executor})
    old_exec = os.environ.get('BB_EXECUTOR')
    os.environ['BB_EXECUTOR'] = executor
    cmds = node_commands(kind, estimator, controller)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    procs = {}
    sim = None
    try:
        for role, cmd in cmds.items():
            procs[role] = bbt.NodeProcess(cmd, env, name=f'{kind}-{role}')
        sim = StandInSim(ctx, rate, plant=make_plant(rate))
        deadline = time.monotonic() + connect_timeout
        while not sim.connected():
            for role, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f'{role} exited with {p.poll()}:\n{p.output()[-2000:]}')
            if time.monotonic() > deadline:
                raise RuntimeError(f'{kind}: nodes not connected within {connect_timeout} s')
            sim.spin_for(0.05)
        # Warm-up: until the estimator publishes (its calibration is over) and the loop runs.
        sim.watch_tilt(True)
        warm_end = time.monotonic() + connect_timeout
        while sim.tilt_seen == 0 and time.monotonic() < warm_end:
            sim.run(0.2, record=False)
        sim.watch_tilt(False)
        if sim.tilt_seen == 0:
            raise RuntimeError(f'{kind}: no /tilt within {connect_timeout} s of running')
        sim.run(warmup, record=False)
        status0 = sim.controller_status
        ps = {role: psutil.Process(p.proc.pid) for role, p in procs.items()}
        me = psutil.Process()
        cpu0 = {role: _cpu_seconds(p) for role, p in ps.items()}
        me0 = me.cpu_times()
        w0 = time.monotonic()
        rec = sim.run(seconds, record=True)
        wall = time.monotonic() - w0
        me1 = me.cpu_times()
        cpu = {role: 100.0 * (_cpu_seconds(p) - cpu0[role]) / wall for role, p in ps.items()}
        cpu['sim'] = 100.0 * ((me1.user - me0.user) + (me1.system - me0.system)) / wall
        sim.spin_for(1.2)      # one more controller status (published once a second)
        status1 = sim.controller_status
        out = rec.result()
        if kind == 'graph' and status0 and status1:
            # answers computed from an estimate vs motor cuts, over about the window
            published = status1.get('published', 0) - status0.get('published', 0)
            computed = status1.get('answered', 0) - status0.get('answered', 0)
            out['controller_computed_pct'] = 100.0 * computed / published if published else 0.0
        out.update(kind=kind, rate=rate, executor=executor, seconds=seconds, cpu=cpu,
                   cpu_nodes=sum(v for k, v in cpu.items() if k != 'sim'),
                   cpu_total=sum(cpu.values()),
                   plant=type(sim.plant).__name__)
        return out
    finally:
        if sim is not None:
            sim.close()
        for p in procs.values():
            p.stop()
        ctx.try_shutdown()
        if old_exec is None:
            os.environ.pop('BB_EXECUTOR', None)
        else:
            os.environ['BB_EXECUTOR'] = old_exec


def _container_command(estimator: str, controller: str, sim_params: dict,
                       intra_process: bool = True) -> list:
    """The four graph nodes of :func:`node_commands` and the sim with ``sim_params`` in one
    component container, with the same parameters."""
    from bb_bringup import container
    from bb_description.robot_params import default_path
    components = [f'{pkg}/{exe}' for pkg, exe in (
        ('bb_imu', 'imu_node'), (_find_encoder_package(), 'encoder_node'),
        ('bb_kalman', ESTIMATORS[estimator]), ('bb_control', CONTROLLERS[controller]),
        ('bb_sim', 'sim_node'))]
    on_sim_time = {'use_sim_time': True}
    params = {'imu': {**on_sim_time, 'seed': 0}, 'encoders': on_sim_time,
              'tilt_estimator': on_sim_time, 'balance_controller': on_sim_time,
              'sim': sim_params}
    return container.command(components, params, [default_path()],
                             intra_process=intra_process)


def _wait_for_the_graph(node, procs, connect_timeout: float, spin) -> None:
    """Until the four graph nodes listen to the sim and the controller publishes (or one
    exited, or ``connect_timeout`` passed: RuntimeError)."""
    deadline = time.monotonic() + connect_timeout
    while not (node.count_subscribers('/sim/imu') >= 1
               and node.count_subscribers('/sim/joint_states') >= 1
               and node.count_publishers('/wheel_pwm') >= 1):
        for role, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f'{role} exited with {p.poll()}:\n{p.output()[-2000:]}')
        if time.monotonic() > deadline:
            raise RuntimeError(f'sim_node variant: nodes not in the graph within '
                               f'{connect_timeout} s')
        spin(0.05)


def _cpu_marker(ps: dict, start: float, end: float, state: dict, cpu_marks: dict):
    """A /sim/status callback: keeps ``state['sim_time']`` and, when sim time first reaches
    ``start`` and ``end``, marks (wall time, CPU seconds of each process in ``ps``)."""
    import json

    def on_status(msg):
        with contextlib.suppress(ValueError, KeyError, TypeError):
            t = float(json.loads(msg.data)['sim_time'])
            state['sim_time'] = t
            for mark, at in (('start', start), ('end', end)):
                if mark not in cpu_marks and t >= at:
                    cpu_marks[mark] = (time.monotonic(),
                                       {r: _cpu_seconds(p) for r, p in ps.items()})
    return on_status


def _sim_node_figures(log: str, start: float, end: float, cpu_marks: dict, procs: dict,
                      rate: float, executor: str, seconds: float, composed: bool,
                      intra_process: bool = True) -> dict:
    """The figures of :func:`measure_sim_node` from its timing log and CPU marks."""
    from bb_sim.loop_timing import latencies_ms, read_log
    kind = ('composed' if intra_process else 'composed_dds') if composed else 'sim_node'
    rows = [r for r in read_log(log) if start <= r[0] * 1e-9 < end]
    lat = latencies_ms(rows)
    n = len(rows)
    missed = sum(1 for r in rows if r[2] is None)
    out = summary(lat)
    out.update(samples=n, missed=missed, missed_pct=100.0 * missed / n if n else math.nan,
               extra_answers=0, late_publish=0)
    if n > 1:
        out['achieved_rate'] = (n - 1) / ((rows[-1][1] - rows[0][1]) / 1e9)
    if 'start' in cpu_marks and 'end' in cpu_marks:
        (w0, c0), (w1, c1) = cpu_marks['start'], cpu_marks['end']
        cpu = {r: 100.0 * (c1[r] - c0[r]) / (w1 - w0) for r in c1}
    else:
        cpu = {r: math.nan for r in procs}
    if composed:   # one process: the nodes and the sim together
        cpu = {'container': cpu.get('sim', math.nan)}
    out.update(kind=kind, rate=rate, executor=executor, seconds=seconds, cpu=cpu,
               cpu_nodes=(math.nan if composed else
                          sum(v for k, v in cpu.items() if k != 'sim')),
               cpu_total=sum(cpu.values()), plant='sim_node (PyBullet, real time)')
    return out


def _wait_for_the_sim_end(sim, timeout: float, state: dict, spin) -> None:
    """Until the sim process ended (RuntimeError if it failed or ran past ``timeout``)."""
    deadline = time.monotonic() + timeout
    while sim.poll() is None:
        if time.monotonic() > deadline:
            raise RuntimeError(f'sim_node did not end (sim time {state["sim_time"]:.2f} s)')
        spin(0.05)
    if sim.poll() != 0:
        raise RuntimeError(f'sim_node exited with {sim.poll()}:\n{sim.output()[-2000:]}')


def measure_sim_node(rate: float, seconds: float, domain_id: int, executor: str = 'events',
                     estimator: str = 'kalman', controller: str = 'lqr', warmup: float = 1.0,
                     lead: float = 2.0, connect_timeout: float = 30.0, composed: bool = False,
                     intra_process: bool = True, progress=print) -> dict:
    """The real graph *with the real sim node* in real time: figures from its timing log.

    ``composed``: the five nodes in one component container (bb_bringup.container), built at
    once (the sim last); CPU is that one process's. ``intra_process`` False: its nodes'
    messages over DDS too (``--no-intra-process``).

    The four graph nodes are started and, once they are in the graph, ``sim_node`` (real time,
    ``rate_factor`` 1, the robot released upright) with ``timing_log``: per sample the monotonic
    time of its publication and of the first ``/wheel_pwm`` after it (bb_sim.loop_timing, the
    stand-in's definition of answer and miss). The window is the samples stamped from
    ``lead + warmup`` to ``lead + warmup + seconds`` of sim time; CPU per process is taken
    between the ``/sim/status`` messages that bracket it (every 0.25 s of sim time), so it
    covers the window to about 0.25 s.
    """
    import tempfile

    import psutil
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import String
    from bb_bringup import graph_testing as bbt
    from bb_description.robot_params import default_path
    from bb_common.node_runtime import make_executor

    env = bbt.graph_env(domain_id, {'BB_EXECUTOR': executor})
    cmds = node_commands('graph', estimator, controller)
    physics = 1000.0 if rate <= 1000.0 and 1000.0 % rate == 0 else rate
    start, end = lead + warmup, lead + warmup + seconds
    tmp = tempfile.mkdtemp(prefix='bb-bench-timing-')
    log = os.path.join(tmp, 'timing.csv')
    sim_params = {'sensor_rate': float(rate), 'physics_rate': float(physics),
                  'rate_factor': 1.0, 'duration': float(end + 0.5), 'status_period': 0.25,
                  'timing_log': log}
    cmds['sim'] = bbt.node_command('bb_sim', 'sim_node', params_files=[default_path()],
                                   params=sim_params)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = Node('bench_watch', context=ctx)
    ex = make_executor(ctx)
    ex.add_node(node)
    procs = {}
    cpu_marks = {}
    state = {'sim_time': 0.0}

    def spin(s):
        t_end = time.monotonic() + s
        while (rem := t_end - time.monotonic()) > 0:
            ex.spin_once(timeout_sec=min(rem, 0.05))

    kind = 'composed' if composed else 'sim_node'
    try:
        for role in () if composed else ('imu', 'encoders', 'estimator', 'controller'):
            procs[role] = bbt.NodeProcess(cmds[role], env, name=f'simnode-{role}')
        if not composed:
            _wait_for_the_graph(node, procs, connect_timeout, spin)
        ps = {}
        node.create_subscription(String, '/sim/status',
                                 _cpu_marker(ps, start, end, state, cpu_marks), 10)
        if composed:
            cmds['sim'] = _container_command(estimator, controller, sim_params, intra_process)
        procs['sim'] = bbt.NodeProcess(cmds['sim'], env, name=f'{kind}-sim')
        ps.update({role: psutil.Process(p.proc.pid) for role, p in procs.items()})
        _wait_for_the_sim_end(procs['sim'], connect_timeout + end * 3, state, spin)
        return _sim_node_figures(log, start, end, cpu_marks, procs, rate, executor, seconds,
                                 composed, intra_process)
    finally:
        for p in procs.values():
            p.stop()
        with contextlib.suppress(Exception):
            ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
        with contextlib.suppress(OSError):
            os.remove(log)
            os.rmdir(tmp)
