"""balance_controller over real DDS: answers, safety cuts, mode switch and refused values.

The test plays sim + estimator: it publishes /clock, /imu/data and /joint_states sample by
sample (5 ms apart in sim time), waits for each /wheel_pwm answer, and compares it with the
pure core fed the same numbers.
"""

import json
import math

import pytest
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String

from bb_common import testing as bbt
from bb_description.robot_params import load_robot_params

from bb_control.controller import BalanceController

PERIOD_NS = 5_000_000
T0_NS = 2_000_000_000


def stamp(t_ns):
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


class Rig:
    """The test's side of the graph."""

    def __init__(self, node, executor, proc):
        self.node, self.executor, self.proc = node, executor, proc
        reliable1 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE)
        self.clock = node.create_publisher(Clock, '/clock', reliable1)
        self.imu = node.create_publisher(Imu, '/imu/data', qos_profile_sensor_data)
        self.js = node.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
        self.pwm = []
        self.status = []
        node.create_subscription(Float64MultiArray, '/wheel_pwm',
                                 lambda m: self.pwm.append(list(m.data)), reliable1)
        node.create_subscription(String, '/balance_controller/status',
                                 lambda m: self.status.append(json.loads(m.data)), 10)
        self.wait(lambda: (node.count_subscribers('/imu/data') >= 1
                           and node.count_subscribers('/joint_states') >= 1
                           and node.count_publishers('/wheel_pwm') >= 1),
                  20.0, 'controller not discovered')

    def wait(self, pred, timeout, what=''):
        bbt.wait_for(pred, timeout, self.executor, describe=lambda: (
            f'{what}; pwm so far {self.pwm[-5:]}; status {self.status[-1:] if self.status else None}'),
            processes=[self.proc])

    def send_clock(self, t_ns):
        self.clock.publish(Clock(clock=stamp(t_ns)))

    def send_js(self, t_ns, phi=0.0, phi_dot=0.0):
        m = JointState()
        m.header.stamp = stamp(t_ns)
        m.name = ['left_wheel_joint', 'right_wheel_joint']
        m.position = [phi, phi]
        m.velocity = [phi_dot, phi_dot]
        self.js.publish(m)

    def send_imu(self, t_ns, theta, theta_dot):
        m = Imu()
        m.header.stamp = stamp(t_ns)
        m.header.frame_id = 'imu_link'
        m.orientation.y = math.sin(theta / 2) if math.isfinite(theta) else math.nan
        m.orientation.w = math.cos(theta / 2) if math.isfinite(theta) else math.nan
        m.angular_velocity.y = theta_dot
        self.imu.publish(m)

    def sample(self, t_ns, theta, theta_dot, phi=0.0, phi_dot=0.0, timeout=5.0):
        """One lockstep period: clock, estimate, joint state; returns the answer (duty)."""
        n = len(self.pwm)
        self.send_clock(t_ns)
        self.send_imu(t_ns, theta, theta_dot)
        self.send_js(t_ns, phi, phi_dot)
        self.wait(lambda: len(self.pwm) > n, timeout, f'no answer to sample {t_ns * 1e-9:.3f} s')
        assert len(self.pwm) == n + 1, f'more than one answer to one sample: {self.pwm[n:]}'
        left, right = self.pwm[-1]
        assert left == right
        return left

    def warm_up(self, t_ns):
        """Joint states alone until one is answered (zero: no estimate): discovery done.

        The test's /imu/data publisher is an estimator connected: each waits for its message
        up to the controller's estimate_timeout (0.5 s wall), then is answered."""
        while True:
            n = len(self.pwm)
            self.send_clock(t_ns)
            self.send_js(t_ns)
            try:
                self.wait(lambda: len(self.pwm) > n, 2.0)
            except AssertionError:
                t_ns += PERIOD_NS
                if t_ns > T0_NS + 30 * PERIOD_NS:
                    raise
                continue
            assert self.pwm[-1] == [0.0, 0.0], self.pwm[-1]
            return t_ns + PERIOD_NS

    def set_params(self, **values):
        from rclpy.parameter_client import AsyncParameterClient
        if not hasattr(self, '_client'):
            self._client = AsyncParameterClient(self.node, 'balance_controller')
        client = self._client
        self.wait(lambda: client.services_are_ready(), 10.0, 'parameter services')
        future = client.set_parameters([Parameter(k.replace('__', '.'), value=v)
                                        for k, v in values.items()])
        self.wait(future.done, 10.0, 'set_parameters')
        return future.result().results


@pytest.fixture
def rig(ros_env, test_node):
    node, executor = test_node
    # arm_delay 0: the node answers as the core with its defaults (arm_delay: its own test)
    with bbt.start_node('bb_control', 'lqr_node', ros_env,
                        params={'use_sim_time': True, 'status_period': 0.05,
                                'arm_delay': 0.0}) as proc:
        yield Rig(node, executor, proc)


def test_by_default_it_arms_release_time_after_it_became_ready(ros_env, test_node):
    """The sim lets go release_time (0.3 s) after the graph is ready: the controller, ready at
    its first valid input, does not drive against the hand before then."""
    node, executor = test_node
    with bbt.start_node('bb_control', 'lqr_node', ros_env,
                        params={'use_sim_time': True, 'status_period': 0.05}) as proc:
        rig = Rig(node, executor, proc)
        t = rig.warm_up(T0_NS)
        first = t
        while t < first + 300_000_000:
            assert rig.sample(t, 0.05, 0.0) == 0.0, f'drove at {(t - first) * 1e-9:.3f} s'
            t += PERIOD_NS
        assert rig.sample(t, 0.05, 0.0) != 0.0
        rig.wait(lambda: any(s.get('armed') for s in rig.status), 5.0, 'armed in the status')


def test_answers_equal_the_core_and_safety_cuts(rig):
    robot = load_robot_params()
    ref = BalanceController(robot, mode='lqr')
    t = rig.warm_up(T0_NS)
    # a short trajectory: tilt decaying, wheels turning
    for k in range(30):
        theta = 0.12 * math.exp(-k / 10)
        theta_dot = -1.2 * math.exp(-k / 10)
        phi, phi_dot = 0.02 * k, 4.0 - 0.1 * k
        got = rig.sample(t, theta, theta_dot, phi, phi_dot)
        want = ref.step(theta, theta_dot, phi, phi_dot, t * 1e-9).duty
        assert got == pytest.approx(want, abs=1e-9), f'sample {k}: node {got}, core {want}'
        assert got != 0.0
        t += PERIOD_NS
    last_est = t - PERIOD_NS

    # NaN in the estimate: cut at once
    assert rig.sample(t, math.nan, 0.0) == 0.0
    t += PERIOD_NS
    assert rig.sample(t, 0.05, math.inf) == 0.0
    t += PERIOD_NS
    rig.wait(lambda: any(s['last_cut_reason'] == 'non-finite input' for s in rig.status), 5.0,
             'status with the cut reason')
    assert rig.sample(t, 0.05, 0.0) != 0.0
    last_est = t
    t += PERIOD_NS

    # the estimator goes silent, joint states go on: zeros answered once older than 50 ms
    answers = []
    while t <= last_est + 80 * 1_000_000:
        n = len(rig.pwm)
        rig.send_clock(t)
        rig.send_js(t)
        if t - last_est > 50_000_000:
            rig.wait(lambda: len(rig.pwm) > n, 5.0, f'no zero for js at {t * 1e-9:.3f}')
            answers.append((t - last_est, rig.pwm[-1]))
        t += PERIOD_NS
    assert answers and all(a[1] == [0.0, 0.0] for a in answers), answers
    assert answers[0][0] <= 55_000_000, f'first cut after {answers[0][0] * 1e-6:.1f} ms'
    rig.wait(lambda: rig.status and rig.status[-1]['last_cut_reason'] == 'stale estimate',
             5.0, 'status stale estimate')
    # while joint states flow their answers are the cut: no extra watchdog message that a
    # lockstep sim could take for the answer to a later sample
    sent_js = rig.status[-1]['counters']['joint_states']
    rig.wait(lambda: rig.status[-1]['counters'].get('watchdog_cuts', 0) > 0
             or rig.status[-1]['counters']['published'] == len(rig.pwm), 5.0, 'status')
    assert rig.status[-1]['counters'].get('watchdog_cuts', 0) == 0, rig.status[-1]['counters']
    assert sent_js > 0


def test_watchdog_cuts_on_silence_in_sim_time(rig):
    t = rig.warm_up(T0_NS)
    for _ in range(3):
        assert rig.sample(t, 0.1, 0.0) != 0.0
        t += PERIOD_NS
    last_est = t - PERIOD_NS
    n = len(rig.pwm)
    # only the clock advances (no joint states either): the sim-time watchdog must cut
    while len(rig.pwm) == n:
        assert t - last_est <= 80_000_000, f'no cut {(t - last_est) * 1e-6:.0f} ms after silence'
        rig.send_clock(t)
        try:
            rig.wait(lambda: len(rig.pwm) > n, 0.2)
        except AssertionError:
            pass
        t += PERIOD_NS
    age_ms = (t - PERIOD_NS - last_est) * 1e-6
    assert rig.pwm[-1] == [0.0, 0.0]
    assert age_ms <= 50 + 10 + 5 + 1e-6, f'watchdog cut when the estimate was {age_ms:.0f} ms old'
    assert age_ms > 50 - 1e-6, f'cut too early: {age_ms:.0f} ms'


def test_fall_cuts_and_rearm_needs_upright(rig):
    t = rig.warm_up(T0_NS)
    assert rig.sample(t, 0.1, 0.0) != 0.0
    for theta in (0.9, 0.5, 0.2):
        t += PERIOD_NS
        assert rig.sample(t, theta, 0.0) == 0.0, f'motors on at {theta} rad after a fall'
    rig.wait(lambda: rig.status and rig.status[-1]['fallen'] and not rig.status[-1]['armed'],
             5.0, 'status fallen')
    t += PERIOD_NS
    assert rig.sample(t, 0.1, 0.0) != 0.0, 'not re-armed upright'
    rig.wait(lambda: rig.status and rig.status[-1]['armed'], 5.0, 'status armed')


def test_mode_switch_and_refused_values(rig):
    t = rig.warm_up(T0_NS)
    duties = []
    for k in range(10):
        duties.append(rig.sample(t, 0.1 * math.exp(-k / 5), -0.5, 0.01 * k, 1.0))
        t += PERIOD_NS
    res = rig.set_params(mode='pid')
    assert res[0].successful, res[0].reason
    for k in range(10, 20):
        duties.append(rig.sample(t, 0.1 * math.exp(-k / 5), -0.5, 0.01 * k, 1.0))
        t += PERIOD_NS
    jump = abs(duties[10] - duties[9])
    assert jump < 0.05, f'duty jump {jump:.4f} at the switch ({duties[8:12]})'
    rig.wait(lambda: rig.status and rig.status[-1]['mode'] == 'pid', 5.0, 'status mode pid')
    for name, value, reason in [('mode', 'foo', 'mode'), ('pid__kp', -1.0, ''),
                                ('fall_angle', math.nan, 'fall_angle'),
                                ('arm_time', -1.0, 'arm_time'),
                                ('rearm_angle', 1.0, 'smaller'),
                                ('lqr__q_diag', [1.0, 1.0, 1.0], '4 finite'),
                                ('lqr__q_diag', [1.0, -1.0, 1.0, 1.0], '4 finite'),
                                ('speed_source', 'gps', 'speed_source')]:
        res = rig.set_params(**{name: value})
        assert not res[0].successful, f'{name}={value} accepted'
        assert reason in res[0].reason, res[0].reason
    rig.wait(lambda: rig.status and rig.status[-1]['mode'] == 'pid', 5.0, 'mode kept')
    assert rig.sample(t, 0.1, 0.0) != 0.0, 'still balancing after refused values'
    res = rig.set_params(mode='lqr', fall_angle=0.6)
    assert res[0].successful and res[1].successful
    rig.wait(lambda: rig.status and rig.status[-1]['mode'] == 'lqr', 5.0, 'status mode lqr')


def test_pid_node_starts_in_pid_and_bad_start_values_exit_2(ros_env, test_node):
    node, executor = test_node
    status = []
    node.create_subscription(String, '/balance_controller/status',
                             lambda m: status.append(json.loads(m.data)), 10)
    with bbt.start_node('bb_control', 'pid_node', ros_env,
                        params={'status_period': 0.05}) as proc:
        bbt.wait_for(lambda: bool(status), 20.0, executor, processes=[proc],
                     describe=lambda: proc.output()[-2000:])
        assert status[-1]['mode'] == 'pid' and not status[-1]['armed']
        assert status[-1]['last_cut_reason'] == 'not armed'
    with bbt.start_node('bb_control', 'lqr_node', ros_env,
                        params={'rearm_angle': 0.9, 'fall_angle': 0.5}) as proc:
        bbt.wait_for(lambda: proc.poll() is not None, 20.0, describe=lambda: proc.output())
        assert proc.poll() == 2, proc.output()
        assert 'rearm_angle' in proc.output(), proc.output()


def test_lagging_estimator_falls_back_in_step(rig):
    """Joint states answered with zeros while no estimate exists; a late estimate (of an
    already answered stamp) is not answered again but makes the next joint state wait for its
    own estimate, so a lockstep sim cannot run away from the estimator."""
    t = rig.warm_up(T0_NS)
    for _ in range(5):
        n = len(rig.pwm)
        rig.send_clock(t)
        rig.send_js(t)
        rig.wait(lambda: len(rig.pwm) > n, 5.0, 'no zero while there is no estimate')
        assert rig.pwm[-1] == [0.0, 0.0]
        t += PERIOD_NS
    late = t - 2 * PERIOD_NS                       # answered already
    n = len(rig.pwm)
    rig.send_imu(late, 0.1, 0.0)
    rig.wait(lambda: rig.status and rig.status[-1]['newest_estimate_stamp'] is not None
             and abs(rig.status[-1]['newest_estimate_stamp'] - late * 1e-9) < 1e-9, 5.0,
             'late estimate registered')
    assert len(rig.pwm) == n, f'an answered stamp was answered again: {rig.pwm[n:]}'
    rig.send_clock(t)
    rig.send_js(t)                                 # must now wait for the estimate of t
    with pytest.raises(AssertionError):
        rig.wait(lambda: len(rig.pwm) > n, 0.3)
    rig.send_imu(t, 0.1, 0.0)
    rig.wait(lambda: len(rig.pwm) > n, 5.0, 'estimate not answered')
    assert rig.pwm[-1][0] > 0.0, rig.pwm[-1]


def test_pending_estimate_uses_the_newest_joint_state_after_its_timeout(rig):
    robot = load_robot_params()
    ref = BalanceController(robot, mode='lqr')
    t = rig.warm_up(T0_NS)
    got = rig.sample(t, 0.1, 0.2, 0.3, 1.0)
    assert got == pytest.approx(ref.step(0.1, 0.2, 0.3, 1.0, t * 1e-9).duty, abs=1e-9)
    t += PERIOD_NS
    n = len(rig.pwm)
    rig.send_clock(t)
    rig.send_imu(t, 0.09, 0.1)          # its joint state never comes
    rig.wait(lambda: len(rig.pwm) > n, 5.0, 'pending estimate never answered')
    want = ref.step(0.09, 0.1, 0.3, 1.0, t * 1e-9).duty     # with the newest joint state
    assert rig.pwm[-1][0] == pytest.approx(want, abs=1e-9), (rig.pwm[-1], want)
    rig.wait(lambda: rig.status and rig.status[-1]['counters'].get('pending_timeouts') == 1,
             5.0, 'pending timeout counted')


def test_lqr_gain_parameter_runs_a_given_gain(rig):
    """`ros2 param set /balance_controller lqr_gain "[...]"` runs that gain (the report's here);
    an empty array goes back to the designed gain; a wrong one is refused, the gain kept."""
    robot = load_robot_params()
    ref = BalanceController(robot, mode='lqr')
    designed = ref.K.tolist()
    seed = [1.0, 0.1129, -37.7177, -1.4959]
    t = rig.warm_up(T0_NS)

    def run(n):
        nonlocal t
        for k in range(n):
            theta, phi = 0.05 * math.cos(k / 4), 0.01 * k
            got = rig.sample(t, theta, -0.1, phi, 2.0)
            want = ref.step(theta, -0.1, phi, 2.0, t * 1e-9).duty
            assert got == pytest.approx(want, abs=1e-9), f'node {got}, core {want}'
            t += PERIOD_NS

    run(5)
    res = rig.set_params(lqr_gain=seed)           # unstable on the model: refused, with why
    assert not res[0].successful and 'does not stabilise' in res[0].reason, res[0].reason
    res = rig.set_params(lqr_gain=[k * 1e6 for k in designed])
    assert not res[0].successful and 'does not stabilise' in res[0].reason, res[0].reason
    run(1)                                        # still the designed gain
    res = rig.set_params(allow_unstable_gain=True, lqr_gain=seed)    # the explicit override
    assert res[0].successful and res[1].successful, (res[0].reason, res[1].reason)
    ref.set_lqr_gain(seed)
    run(5)
    rig.wait(lambda: rig.status and rig.status[-1]['lqr_gain'] == seed
             and rig.status[-1]['lqr_gain_given'], 5.0, 'status with the given gain')
    for bad, reason in [([1.0, 2.0, 3.0], '4 finite'), ([1.0, math.nan, 0.0, 0.0], '4 finite'),
                        ('seed', 'empty or 4')]:
        res = rig.set_params(lqr_gain=bad)
        assert not res[0].successful, f'lqr_gain={bad!r} accepted'
        assert reason in res[0].reason, res[0].reason
    run(2)                                       # still the report's gain
    res = rig.set_params(lqr_gain=[])
    assert res[0].successful, res[0].reason
    ref.set_lqr_gain([])
    run(3)
    rig.wait(lambda: rig.status and rig.status[-1]['lqr_gain'] == pytest.approx(designed)
             and not rig.status[-1]['lqr_gain_given'], 5.0, 'status back to the designed gain')


# balance_controller answers a sample once it has the estimator's /imu/data of it.
#
# The estimator publishes one /imu/data per raw sample; for a sample it has no estimate of it
# says so the REP-145 way (orientation_covariance[0] = -1). Once the controller has heard the
# estimator, a joint state waits for that message: during the estimator's start-up that keeps
# a lockstep graph in step with the slower IMU -> estimator chain, and after it a dropped
# sample is answered with the newest estimate held.

QUIET = 0.3   # s: how long "no answer yet" is checked for (< estimate_timeout, 0.5 s)


def quiet_for(rig, seconds, n):
    """True if no new /wheel_pwm arrived for ``seconds`` (the answer must be held back)."""
    try:
        bbt.wait_for(lambda: len(rig.pwm) > n, seconds, rig.executor)
    except AssertionError:
        return True
    return False


def send_no_estimate(rig, t_ns):
    """The estimator's /imu/data of a sample it has no estimate for (REP-145)."""
    m = Imu()
    m.header.stamp = stamp(t_ns)
    m.header.frame_id = 'imu_link'
    m.orientation.w = 1.0
    m.orientation_covariance[0] = -1.0
    m.angular_velocity_covariance[0] = -1.0
    rig.imu.publish(m)


def test_answers_wait_for_the_estimators_message_of_the_sample(rig):
    # Nothing heard from an estimator yet: joint states alone are answered [0, 0] at once.
    # Once it was heard, they wait for its message of their stamp.
    t = rig.warm_up(T0_NS)
    for _ in range(20):
        send_no_estimate(rig, t)               # the start-up: "no estimate", then its joint state
        n = len(rig.pwm)
        rig.send_clock(t)
        rig.send_js(t)
        rig.wait(lambda: len(rig.pwm) > n, 5.0, 'no answer to a start-up sample')
        assert rig.pwm[-1] == [0.0, 0.0], rig.pwm[-1]
        t += PERIOD_NS
        n = len(rig.pwm)
        rig.send_clock(t)
        rig.send_js(t)
        if quiet_for(rig, QUIET, n):
            break
        t += PERIOD_NS                 # the controller had not matched the publisher yet
    else:
        pytest.fail(f'joint states kept being answered without waiting: {rig.pwm[-3:]}')
    send_no_estimate(rig, t)
    rig.wait(lambda: len(rig.pwm) > n, 5.0, 'no answer after the "no estimate" of the sample')
    assert rig.pwm[-1] == [0.0, 0.0], rig.pwm[-1]
    assert len(rig.pwm) == n + 1
    t += PERIOD_NS

    # The first estimate is computed, not lost to a race with its joint state.
    robot = load_robot_params()
    ref = BalanceController(robot, mode='lqr')
    got = rig.sample(t, 0.05, -0.2, 0.01, 1.0)
    want = ref.step(0.05, -0.2, 0.01, 1.0, t * 1e-9).duty
    assert got == pytest.approx(want, abs=1e-9) and got != 0.0, (got, want)
    t += PERIOD_NS

    # After the start-up a dropped sample ("no estimate") holds the newest estimate.
    n = len(rig.pwm)
    rig.send_clock(t)
    rig.send_js(t, 0.02, 1.1)
    assert quiet_for(rig, QUIET, n), 'answered before the estimator\'s message arrived'
    send_no_estimate(rig, t)
    rig.wait(lambda: len(rig.pwm) > n, 5.0, 'no answer after a "no estimate"')
    want = ref.step(0.05, -0.2, 0.02, 1.1, t * 1e-9).duty
    assert rig.pwm[-1][0] == pytest.approx(want, abs=1e-9), (rig.pwm[-1], want)
    t += PERIOD_NS

    # Once the estimator was heard a joint state waits for its /imu/data however long it takes
    # (past estimate_timeout): no wall clock decides a lockstep answer.
    n = len(rig.pwm)
    rig.send_clock(t)
    rig.send_js(t, 0.03, 1.2)
    assert quiet_for(rig, 0.8, n), 'answered without the estimator\'s message'
    got = rig.sample(t, 0.04, -0.1, 0.03, 1.2)
    want = ref.step(0.04, -0.1, 0.03, 1.2, t * 1e-9).duty
    assert got == pytest.approx(want, abs=1e-9), (got, want)


def test_on_sigterm_it_zeroes_the_motors_labelled_and_exits(ros_env, test_node):
    """SIGTERM (what the launcher's death sends) while driving: the last /wheel_pwm is a zero
    named balance_controller (the sim's arbitration takes it), and the node exits 0."""
    import os
    import signal
    node, executor = test_node
    labels = []
    reliable1 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(
        Float64MultiArray, '/wheel_pwm',
        lambda m: labels.append(m.layout.dim[0].label if m.layout.dim else ''), reliable1)
    with bbt.start_node('bb_control', 'lqr_node', ros_env,
                        params={'use_sim_time': True, 'arm_delay': 0.0}) as proc:
        rig = Rig(node, executor, proc)
        t = rig.warm_up(T0_NS)
        for _ in range(5):
            assert rig.sample(t, 0.1, 0.0) != 0.0   # driving
            t += PERIOD_NS
        n = len(rig.pwm)
        os.killpg(proc.proc.pid, signal.SIGTERM)
        bbt.wait_for(lambda: proc.poll() is not None and len(rig.pwm) > n, 10.0, executor,
                     describe=lambda: f'exit {proc.poll()}, pwm after SIGTERM {rig.pwm[n:]}')
        assert proc.poll() == 0, proc.output()[-2000:]
    assert rig.pwm[-1] == [0.0, 0.0], rig.pwm[n:]
    assert labels[-1] == 'balance_controller', labels[-3:]
