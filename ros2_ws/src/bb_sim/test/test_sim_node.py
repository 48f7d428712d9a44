"""The sim node over real DDS: topics, rates, stamps, lockstep, reset, push, refused commands."""

import json
import math
import os
import re
import signal
import time

import pytest
from bb_common.testing import node_command, start_node, start_process, wait_for
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger

from bb_common.parameters import yaml_problems
from bb_sim.sim_node import PARAMS

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                      'config', 'sim.yaml')
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
# Best effort like the sensor-data profile (so it matches the sim's publishers), but a deep
# queue: a probe busy on a loaded machine must not drop what the sim did publish.
PROBE_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Probe:
    """Subscribes to everything the sim publishes; records (wall time, message)."""

    def __init__(self, node):
        self.node = node
        self.imu, self.joints, self.tilt, self.clock, self.status = [], [], [], [], []
        node.create_subscription(Imu, '/sim/imu', self._rec(self.imu), PROBE_QOS)
        node.create_subscription(JointState, '/sim/joint_states', self._rec(self.joints),
                                 PROBE_QOS)
        node.create_subscription(Float64, '/sim/tilt', self._rec(self.tilt), PROBE_QOS)
        node.create_subscription(Clock, '/clock', self._rec(self.clock), CLOCK_QOS)
        node.create_subscription(String, '/sim/status', self._rec(self.status), 10)
        self.pwm = node.create_publisher(Float64MultiArray, '/wheel_pwm', COMMAND_QOS)

    @staticmethod
    def _rec(store):
        return lambda msg: store.append((time.monotonic(), msg))

    def last_status(self) -> dict:
        return json.loads(self.status[-1][1].data) if self.status else {}

    def send(self, *duties):
        self.pwm.publish(Float64MultiArray(data=[float(d) for d in duties]))


def call(node, executor, name, timeout=10.0):
    client = node.create_client(Trigger, name)
    wait_for(lambda: client.service_is_ready(), timeout, executor, describe=lambda: name)
    future = client.call_async(Trigger.Request())
    wait_for(future.done, timeout, executor, describe=lambda: f'{name} answer')
    return future.result()


def test_yaml_defaults_equal_code_defaults():
    assert yaml_problems(CONFIG, 'sim', PARAMS) == []


def test_real_time_publishes_every_topic_at_the_sensor_rate(ros_env, test_node):
    node, executor = test_node
    probe = Probe(node)
    with start_node('bb_sim', 'sim_node', ros_env,
                    params={'sensor_rate': 200.0, 'status_period': 0.2,
                            'wait_for_ready': False}) as proc:
        wait_for(lambda: len(probe.imu) >= 300, 30.0, executor, processes=[proc],
                 describe=lambda: f'{len(probe.imu)} /sim/imu samples')
    imu = probe.imu[-250:]
    stamps = [stamp(m) for _, m in imu]
    steps = {b - a for a, b in zip(stamps, stamps[1:])}
    # best effort may drop a sample, but every stamp is on the 5 ms grid of sim time
    assert all(s % 5_000_000 == 0 for s in stamps), stamps[:5]
    assert min(steps) == 5_000_000, sorted(steps)[:5]
    missing = (stamps[-1] - stamps[0]) // 5_000_000 + 1 - len(stamps)
    assert missing <= 5, f'{missing} of {len(stamps)} samples missed'
    wall = imu[-1][0] - imu[0][0]
    rate = (len(imu) - 1) / wall
    sim_rate = (stamps[-1] - stamps[0]) * 1e-9 / wall
    # paced to the wall clock: never ahead of real time (a loaded machine may hold it back; the
    # samples per sim second are checked above, the lag is not this test's to judge)
    assert rate < 250 and 0.2 < sim_rate < 1.2, (
        f'received {rate:.1f} /sim/imu per wall s, sim time at {sim_rate:.2f} x real time')
    # every topic, same stamps
    joint_stamps = {stamp(m) for _, m in probe.joints}
    clock_stamps = {m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in probe.clock}
    assert len(set(stamps) - joint_stamps) <= 5, 'joint_states and imu stamps differ'
    # /clock keeps the last 1 at both ends: a busy probe may skip some, never a foreign stamp
    missed = len(set(stamps) - clock_stamps)
    assert missed <= len(stamps) // 5, f'/clock missed {missed} of {len(stamps)} sample times'
    assert all(c % 5_000_000 == 0 for c in clock_stamps)
    assert len(probe.tilt) >= 200 and len(probe.status) >= 2
    js = probe.joints[-1][1]
    assert list(js.name) == ['left_wheel_joint', 'right_wheel_joint']
    assert len(js.position) == len(js.velocity) == len(js.effort) == 2
    m = imu[-1][1]
    assert m.header.frame_id == 'imu_link'
    assert m.linear_acceleration.z == pytest.approx(9.81, abs=0.05), m.linear_acceleration
    assert m.orientation.w == pytest.approx(1.0, abs=1e-3)
    status = probe.last_status()
    assert status['refused_commands'] == 0 and status['sim_time'] > 1.0, status


def test_real_time_loop_timing_in_status_and_log(ros_env, test_node, tmp_path):
    """The sim measures each sample's wait for its /wheel_pwm (docs/simulator.md): answered
    samples in /sim/status "loop" and in the timing_log CSV; unanswered ones counted missed."""
    from bb_sim.loop_timing import latencies_ms, read_log
    node, executor = test_node
    probe = Probe(node)
    answering = [True]
    node.create_subscription(JointState, '/sim/joint_states',
                             lambda msg: answering[0] and probe.send(0.0, 0.0),
                             qos_profile_sensor_data)
    log = tmp_path / 'timing.csv'
    params = {'status_period': 0.2, 'timing_log': str(log), 'wait_for_ready': False}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: probe.last_status().get('loop', {}).get('n', 0) >= 20, 30.0,
                 executor, processes=[proc], describe=lambda: f'{probe.last_status()}')
        answering[0] = False
        before = probe.last_status()['loop']['total']['missed']
        wait_for(lambda: probe.last_status()['loop']['total']['missed'] >= before + 40, 10.0,
                 executor, processes=[proc], describe=lambda: f'{probe.last_status()}')
    loop = probe.last_status()['loop']
    assert loop['n'] == 0 and loop['missed'] > 0, loop       # a silent window
    rows = read_log(str(log))             # the node was stopped: the file is complete
    assert len(rows) >= 100 and all(s % 5_000_000 == 0 for s, _, _ in rows), rows[:3]
    stamps = [s for s, _, _ in rows]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    lat = latencies_ms(rows)
    # before the next sample, which a loaded machine may publish late: a sanity bound only
    assert len(lat) >= 20 and all(0.0 <= x < 100.0 for x in lat), sorted(lat)[-5:]
    assert sum(1 for r in rows if r[2] is None) >= 40


def test_lockstep_waits_for_each_answer_and_counts_timeouts(ros_env, test_node):
    node, executor = test_node
    probe = Probe(node)
    answered = []
    answering = [True]

    def answer(msg):
        if answering[0]:
            answered.append(stamp(msg))
            probe.send(0.0, 0.0)

    node.create_subscription(JointState, '/sim/joint_states', answer, qos_profile_sensor_data)
    params = {'lockstep': True, 'lockstep_timeout': 0.25, 'status_period': 0.05,
              'release_time': 0.0, 'wait_for_ready': False}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: len(answered) >= 300, 30.0, executor, processes=[proc],
                 describe=lambda: f'{len(answered)} samples answered')
        # Everything answered so far: the sim never stepped without an answer.
        status = probe.last_status()
        stamps = [stamp(m) for _, m in probe.joints]
        steps = {b - a for a, b in zip(stamps, stamps[1:])}
        assert steps == {5_000_000}, sorted(steps)[:5]
        assert status.get('lockstep_timeouts') == 0, status
        # in lockstep every sample waits for its answer: none is missed
        assert status['loop']['total']['missed'] <= 1, status   # the very first, if any
        # Silence: one sample per lockstep_timeout, each counted.
        answering[0] = False
        last = answered[-1]          # the last sample answered (the next one follows it)
        t0 = time.monotonic()
        wait_for(lambda: probe.last_status().get('lockstep_timeouts', 0) >= 3, 10.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')
        elapsed = time.monotonic() - t0
        # counted by stamp after the last answered one, not by how many the probe had
        # recorded when the answering stopped (its recording subscription may not have taken
        # that last sample yet: it was then counted as one of the silence)
        samples = sum(1 for _, m in probe.joints if stamp(m) > last)
        timeouts = probe.last_status()['lockstep_timeouts']
    assert elapsed > 0.5, f'3 timeouts of 0.25 s took only {elapsed:.2f} s'
    assert samples <= timeouts + 1, (
        f'{samples} samples after the last answered one ({last} ns) in {elapsed:.2f} s, '
        f'{timeouts} timeouts: {[stamp(m) for _, m in probe.joints if stamp(m) > last]}')


def lockstep_run(ros_env, node, executor, samples=200):
    """A fake controller answering each /sim/imu with a duty from its tilt: {stamp: tilt}."""
    probe = Probe(node)
    tilts = {}

    def answer(msg):
        tilt = 2 * math.atan2(msg.orientation.y, msg.orientation.w)
        tilts[stamp(msg)] = tilt
        # 0 while held at 0.02 rad: an unanswered first sample (the graph starting) then
        # makes no difference
        duty = 8.0 * (tilt - 0.02)
        probe.send(duty, duty)

    sub = node.create_subscription(Imu, '/sim/imu', answer, qos_profile_sensor_data)
    params = {'lockstep': True, 'initial_tilt': 0.02, 'release_time': 0.05,
              'status_period': 0.1, 'wait_for_ready': False}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: len(tilts) >= samples, 30.0, executor, processes=[proc],
                 describe=lambda: f'{len(tilts)} samples')
        status = probe.last_status()
    node.destroy_subscription(sub)
    assert status.get('lockstep_timeouts') == 0, status
    return tilts


def test_lockstep_is_deterministic(ros_env, test_node):
    node, executor = test_node
    first = lockstep_run(ros_env, node, executor)
    second = lockstep_run(ros_env, node, executor)
    common = sorted(set(first) & set(second))
    assert len(common) >= 190, f'only {len(common)} common sample stamps'
    spread = max(first.values()) - min(first.values())
    assert spread > 0.005, f'the robot should move (tilt spread {spread:.4f} rad)'
    diff = max(abs(first[t] - second[t]) for t in common)
    assert diff == 0.0, f'two lockstep runs differ by up to {diff:.3g} rad'


def test_reset_returns_to_the_initial_state(ros_env, test_node):
    node, executor = test_node
    probe = Probe(node)
    params = {'initial_tilt': 0.1, 'release_time': 0.1, 'rate_factor': 2.0,
              'status_period': 0.1, 'wait_for_ready': False}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: probe.tilt and probe.tilt[-1][1].data > 0.5, 20.0, executor,
                 processes=[proc], describe=lambda: f'{len(probe.tilt)} tilts')
        before = stamp(probe.imu[-1][1])
        result = call(node, executor, '/sim/reset')
        assert result.success, result.message
        # the message names the sim time at which the new episode starts
        start = round(float(re.search(r'sim time ([0-9.]+) s', result.message).group(1)) * 1e9)
        wait_for(lambda: probe.imu and stamp(probe.imu[-1][1]) > start + 20_000_000, 10.0,
                 executor, processes=[proc])
        held = [m for _, m in probe.imu if start <= stamp(m) < start + 90_000_000]
        js = [m for _, m in probe.joints if start <= stamp(m) < start + 90_000_000]
    assert start > before, ('sim time must not run backwards', start, before)
    assert len(held) >= 5 and js, f'{len(held)} samples while held'
    for m in held:   # held at the initial tilt, at rest
        tilt = 2 * math.atan2(m.orientation.y, m.orientation.w)
        assert tilt == pytest.approx(0.1, abs=1e-5), tilt
        assert m.angular_velocity.y == pytest.approx(0.0, abs=1e-3)
    assert max(abs(p) for m in js for p in m.position) < 1e-3, js[0]


@pytest.mark.parametrize('rig_hold', [False, True])
def test_rig_mode_drives_the_tilt_through_the_profile(ros_env, test_node, rig_hold):
    node, executor = test_node
    probe = Probe(node)
    amplitude, period, release = 0.2, 0.4, 0.1
    params = {'mode': 'rig', 'rig_profile': 'sine', 'rig_amplitude': amplitude,
              'rig_period': period, 'rig_hold': rig_hold, 'release_time': release,
              'rate_factor': 4.0}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: len(probe.imu) >= 100, 20.0, executor, processes=[proc],
                 describe=lambda: f'{len(probe.imu)} samples')
    t0 = release if rig_hold else 0.0
    for _, m in probe.imu:
        t = stamp(m) * 1e-9
        tilt = 2 * math.atan2(m.orientation.y, m.orientation.w)
        expected = amplitude * math.sin(2 * math.pi * (t - t0) / period) if t >= t0 else 0.0
        assert tilt == pytest.approx(expected, abs=1e-6), (t, tilt, expected)


def test_scheduled_push_tips_the_robot_at_push_time(ros_env, test_node):
    node, executor = test_node
    probe = Probe(node)
    # lockstep with the probe answering: the sim waits at t = 0 until the probe listens
    node.create_subscription(Imu, '/sim/imu', lambda m: probe.send(0.0, 0.0), PROBE_QOS)
    params = {'lockstep': True, 'lockstep_timeout': 0.5, 'release_time': 0.05,
              'wait_for_ready': False, 'push_time': 0.1, 'push_impulse': -0.3, 'push_height': 0.2,
              'status_period': 0.05}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: probe.imu and stamp(probe.imu[-1][1]) > 200_000_000, 20.0,
                 executor, processes=[proc])
        wait_for(lambda: probe.last_status().get('pushes') == 1, 5.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')
    rates = {stamp(m): m.angular_velocity.y for _, m in probe.imu}
    before = [w for t, w in rates.items() if t <= 100_000_000]
    after = [w for t, w in rates.items() if 105_000_000 <= t <= 150_000_000]
    assert before and after, (len(before), len(after), len(rates), min(rates), max(rates))
    # upright and still until the push; a backward push above the centre of mass tips it back
    assert max(abs(w) for w in before) < 1e-6, before
    assert max(after) < -0.5, f'tilt rate after a -0.3 N s push: {after}'


def test_bad_commands_are_refused_counted_and_the_last_valid_one_kept(ros_env, test_node):
    node, executor = test_node
    probe = Probe(node)
    params = {'release_time': 1.0e5, 'wait_for_ready': False, 'status_period': 0.05,
              'command_timeout': 0.5,
              'push_impulse': 0.1}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        wait_for(lambda: probe.pwm.get_subscription_count() > 0 and probe.status, 20.0,
                 executor, processes=[proc])

        def speed():
            return probe.joints[-1][1].velocity[0] if probe.joints else 0.0

        # held robot resting on its wheels: at duty 0.5 the tyres creep at a few rad/s
        probe.send(0.5, 0.5)
        wait_for(lambda: speed() > 1.0, 5.0, executor, processes=[proc],
                 describe=lambda: f'wheel speed {speed()}, status {probe.last_status()}')
        # /wheel_pwm keeps the last 1: one at a time, each counted
        for k, bad in enumerate(([0.1], [math.nan, 0.0], [0.0, math.inf], [0.1, 0.2, 0.3])):
            probe.send(*bad)
            wait_for(lambda: probe.last_status().get('refused_commands') == k + 1, 5.0,
                     executor, processes=[proc], describe=lambda: f'status {probe.last_status()}')
        # still the last valid command
        assert speed() > 1.0, speed()
        assert 'refused' in proc.output()
        # no more commands: after command_timeout the motors are off (braking), counted once
        wait_for(lambda: probe.last_status().get('command_timeouts') == 1, 5.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')
        wait_for(lambda: abs(speed()) < 0.05, 2.0, executor,
                 describe=lambda: f'wheel speed {speed()}')
        result = call(node, executor, '/sim/push')
        assert result.success
        wait_for(lambda: probe.last_status().get('pushes') == 1, 5.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')


def set_parameter(node, executor, name, value):
    client = node.create_client(SetParameters, '/sim/set_parameters')
    wait_for(lambda: client.service_is_ready(), 10.0, executor)
    future = client.call_async(SetParameters.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg()]))
    wait_for(future.done, 10.0, executor)
    return future.result().results[0]


def test_parameters_at_run_time_are_checked(ros_env, test_node):
    node, executor = test_node
    with start_node('bb_sim', 'sim_node', ros_env, params={'release_time': 0.0}) as proc:
        result = set_parameter(node, executor, 'gear_backlash', math.nan)
        assert not result.successful and 'nan' in result.reason.lower(), result.reason
        result = set_parameter(node, executor, 'motor_dead_zone', 1.5)
        assert not result.successful, result.reason
        result = set_parameter(node, executor, 'physics_rate', 2000.0)
        assert not result.successful, 'physics_rate is read-only'
        result = set_parameter(node, executor, 'gear_backlash', 0.05)
        assert result.successful, result.reason
        result = set_parameter(node, executor, 'pwm_bits', 8)
        assert result.successful, result.reason
        probe = Probe(node)
        wait_for(lambda: len(probe.status) >= 2, 10.0, executor, processes=[proc])
        # SIGTERM stops it cleanly
        os.kill(proc.proc.pid, signal.SIGTERM)
        wait_for(lambda: proc.poll() is not None, 10.0)
        assert proc.poll() == 0, proc.output()[-2000:]
        assert 'Traceback' not in proc.output(), proc.output()[-2000:]


def test_duration_ends_the_node_with_status_0(ros_env):
    cmd = node_command('bb_sim', 'sim_node',
                       params={'duration': 0.5, 'rate_factor': 0.0, 'physics_rate': 2000.0,
                               'wait_for_ready': False})
    with start_process(cmd, ros_env, name='sim_node') as proc:
        wait_for(lambda: proc.poll() is not None, 20.0, describe=lambda: proc.output()[-2000:])
        assert proc.poll() == 0, proc.output()[-2000:]


def test_bad_physics_rate_is_refused_with_exit_status_2(ros_env):
    cmd = node_command('bb_sim', 'sim_node', params={'physics_rate': 1000.0,
                                                      'sensor_rate': 300.0})
    with start_process(cmd, ros_env, name='sim_node') as proc:
        wait_for(lambda: proc.poll() is not None, 20.0, describe=lambda: proc.output()[-2000:])
        out = proc.output()
        assert proc.poll() == 2, out[-2000:]
        assert 'integer multiple' in out, out[-2000:]


def test_the_body_is_held_until_the_graph_is_ready(ros_env, test_node):
    """Released release_time after the last readiness topic said ready, never before."""
    from bb_common.readiness import Readiness, ready_qos, to_message
    from diagnostic_msgs.msg import DiagnosticArray
    node, executor = test_node
    probe = Probe(node)
    est = node.create_publisher(DiagnosticArray, '/tilt_estimator/ready', ready_qos())
    ctrl = node.create_publisher(DiagnosticArray, '/balance_controller/ready', ready_qos())
    params = {'initial_tilt': 0.1, 'release_time': 0.2, 'rate_factor': 2.0,
              'status_period': 0.05}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        est.publish(to_message('/tilt_estimator', Readiness(True, 0, 'estimating')))
        ctrl.publish(to_message('/balance_controller', Readiness(False, 0, 'no estimate')))
        # the sim heard both (latched: however late it matched) and says what it waits for
        wait_for(lambda: probe.last_status().get('release', '').endswith(
            'waiting for /balance_controller/ready (no estimate)'), 30.0, executor,
            processes=[proc], describe=lambda: f'status {probe.last_status()}')
        t1 = probe.last_status()['sim_time']
        # 2 s of sim time more: still held
        wait_for(lambda: probe.last_status().get('sim_time', 0.0) > t1 + 2.0, 20.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')
        status = probe.last_status()
        assert status['held'] and status['released_at'] is None, status
        assert '/balance_controller/ready (no estimate)' in status['release'], status
        assert '/tilt_estimator/ready' not in status['release'], status
        assert max(abs(m.data - 0.1) for _, m in probe.tilt) < 1e-9
        # the controller is ready as of a sample stamp (one 1 s ahead of what the probe heard,
        # so that the message is there in time): released release_time after it
        ready_ns = stamp(probe.imu[-1][1]) + 1_000_000_000
        ctrl.publish(to_message('/balance_controller', Readiness(True, ready_ns, 'ready')))
        wait_for(lambda: probe.last_status().get('released_at') is not None, 20.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')
        released = probe.last_status()['released_at']
        assert released == pytest.approx(ready_ns * 1e-9 + 0.2, abs=0.0051), released
        # a free body at 0.1 rad with the motors off falls
        wait_for(lambda: probe.tilt[-1][1].data > 0.3, 20.0, executor, processes=[proc])


def test_a_graph_that_stops_being_ready_delays_the_release(ros_env, test_node):
    from bb_common.readiness import Readiness, ready_qos, to_message
    from diagnostic_msgs.msg import DiagnosticArray
    node, executor = test_node
    probe = Probe(node)
    est = node.create_publisher(DiagnosticArray, '/tilt_estimator/ready', ready_qos())
    ctrl = node.create_publisher(DiagnosticArray, '/balance_controller/ready', ready_qos())
    params = {'release_time': 100.0, 'rate_factor': 4.0, 'status_period': 0.05}
    with start_node('bb_sim', 'sim_node', ros_env, params=params) as proc:
        ctrl.publish(to_message('/balance_controller', Readiness(True, 0, 'ready')))
        est.publish(to_message('/tilt_estimator', Readiness(True, 0, 'estimating')))
        wait_for(lambda: 'release at' in probe.last_status().get('release', ''), 30.0,
                 executor, processes=[proc], describe=lambda: f'status {probe.last_status()}')
        # the estimator restarts its calibration before the release: held again
        est.publish(to_message('/tilt_estimator', Readiness(False, 0, 'calibrating')))
        wait_for(lambda: 'calibrating' in probe.last_status().get('release', ''), 30.0,
                 executor, processes=[proc], describe=lambda: f'status {probe.last_status()}')
        t1 = probe.last_status()['sim_time']
        wait_for(lambda: probe.last_status().get('sim_time', 0.0) > t1 + 2.0, 20.0, executor,
                 processes=[proc], describe=lambda: f'status {probe.last_status()}')
        status = probe.last_status()
        assert status['held'] and 'calibrating' in status['release'], status
