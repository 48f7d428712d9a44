"""Node ``balance_controller``: the balance controller between the estimate and the motors.

A thin shell around :class:`bb_control.controller.BalanceController`. ``lqr_node`` and
``pid_node`` start the same node in mode ``lqr`` / ``pid``; ``mode`` can be changed at run time
(bumpless).

Inputs: ``/imu/data`` (orientation -> tilt = pitch about +y; ``angular_velocity.y`` = the
bias-corrected tilt rate) and ``/joint_states`` (mean angle and speed of ``left_wheel_joint`` and
``right_wheel_joint``, relative to the body), both with the sensor-data QoS. Output:
``/wheel_pwm`` ``[left, right]`` duty in [-1, 1] (reliable, keep last 1) and a JSON status on
``/balance_controller/status`` (std_msgs/String).

Which sample each ``/wheel_pwm`` answers, and with what, is the pure
:class:`bb_control.answering.AnswerRule` (the batch path runs the same class): each sample
stamp is answered once, when the estimator's ``/imu/data`` and the ``/joint_states`` of that
stamp are both in, so lockstep is deterministic. An ``/imu/data`` without an orientation
(REP-145 ``orientation_covariance[0] = -1``: the estimator has no estimate of that sample) is
answered without an estimate. ``pending_timeout``/``estimate_timeout`` (wall clock) and a
sim-time watchdog (every ``watchdog_period``) cover messages that never come.

A new sim episode (``/sim/episode``, optional, :mod:`bb_common.episode`: a reset) restarts the
controller as at its start: not ready, not armed, ``arm_delay`` again once ready; inputs stamped
before the episode's start are dropped (counted). A sample stamp earlier than the newest one by
more than one second (a sim restarted from 0, a replay) restarts it too.

Every ``/wheel_pwm`` names its sender in ``layout.dim[0].label`` (the node's name): the sim
takes commands only from the sender it is configured for (docs/simulator.md). A
``/joint_states`` without both wheel joints, with lengths that disagree or non-finite values is
dropped and counted by reason (``malformed_joint_states_*`` in the status and on ``/diagnostics``).
"""

from __future__ import annotations

import collections
import json
import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from bb_common import episode as episodes
from bb_common.fresh import factory
from bb_common.joint_states import joint_state_error, wheel_means
from bb_common.node_params import NodeParameters
from bb_common.node_runtime import run_node
from bb_common.parameters import Param, ParamTable
from bb_common.quaternion import imu_pitch
from bb_common.readiness import ReadyPublisher
from bb_common.robot_ros import declare_robot_params
from bb_common.stamps import clock_ns, stamp_ns

from bb_control import controller as core
from bb_control import answering
from bb_control.answering import AnswerRule
from bb_control.controller import MODES, BalanceController, SafetyLimits
from bb_control.observer import DEFAULT_COMMAND_GATE
from bb_control.pid import PidGains

_new_command = factory(Float64MultiArray)   # = Float64MultiArray(), faster
WARN_PERIOD = 5.0                  # s between repeated warnings of one kind
STOP_ACK_WAIT = 0.2                # wall s the last zero on the way out waits to be acknowledged

_PID_KEYS = tuple(f'pid.{k}' for k in core.DEFAULT_PID)
_GAIN_MAX = 1e4
_PID_DOC = {
    'kp': ('proportional gain on the tilt error', 'V/rad', _GAIN_MAX),
    'ki': ('integral gain', 'V/(rad s)', _GAIN_MAX),
    'kd': ('derivative gain on the bias-corrected gyro rate', 'V/(rad/s)', _GAIN_MAX),
    'i_limit': ('the tilt integral is clamped to [-i_limit, i_limit]', 'rad s', 100.0),
    'k_x': ('outer loop: tilt set-point per metre of travel', 'rad/m', 10.0),
    'k_v': ('outer loop: tilt set-point per m/s of speed', 'rad/(m/s)', 10.0),
    'max_tilt_ref': ('outer loop: |tilt set-point| limit', 'rad', 0.5),
}


def _limits(values) -> SafetyLimits:
    return SafetyLimits(values['fall_angle'], values['rearm_angle'], values['input_timeout'],
                        values['arm_time'], values['arm_delay'])


def _pid_values(values) -> dict:
    return {k[len('pid.'):]: float(values[k]) for k in _PID_KEYS}


def gain_shape_problem(value) -> str | None:
    """Why ``value`` is not an acceptable ``lqr_gain`` (None if it is): empty or 4 numbers."""
    if isinstance(value, (str, bytes, bool, int, float)) or not (
            value is None or hasattr(value, '__len__')):
        return f'lqr_gain must be empty or 4 numbers, got {value!r}'
    if value is None or len(value) == 0:      # any empty array (its type is not known)
        return None
    vals = list(value)
    if len(vals) != 4 or not all(not isinstance(v, bool) and isinstance(v, (int, float))
                                 and math.isfinite(v) for v in vals):
        return f'lqr_gain must be empty or 4 finite numbers, got {vals!r}'
    return None


def _controller_problem(values) -> str | None:
    """The rules between the controller's parameters: its limits and PID gains build."""
    try:
        _limits(values)
        PidGains(output_limit=1.0, **_pid_values(values))   # any limit > 0: checks the gains
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


#: The controller's parameters (config/controller.yaml holds the same defaults, but for the
#: ones marked yaml=False; a test checks). ``mode``'s default is the executable's choice.
PARAMS = ParamTable((
    Param('mode', 'lqr', 'controller; can be changed at run time (bumpless)', choices=MODES,
          yaml=False),
    Param('fall_angle', core.DEFAULT_FALL_ANGLE, 'motors off beyond this |tilt|', 'rad',
          range=(0.01, 1.5)),
    Param('rearm_angle', core.DEFAULT_REARM_ANGLE, 'after a fall, motors on again only within '
          'this |tilt| (< fall_angle)', 'rad', range=(0.005, 1.5)),
    Param('input_timeout', core.DEFAULT_INPUT_TIMEOUT, 'motors off when the newest estimate is '
          'older than this', 's (sim time)', range=(0.001, 10.0)),
    Param('arm_time', core.DEFAULT_ARM_TIME, 'sim time before which the controller does not arm '
          '(motors off); e.g. the sim\'s release_time, so that it does not drive against the '
          'hand holding the body; 0 = arm as soon as upright', 's', range=(0.0, 1.0e6)),
    Param('arm_delay', core.DEFAULT_ARM_DELAY, 'time after the controller first became ready '
          '(fresh estimates and joint states) before it arms: the sim lets go of the held body '
          'release_time after the graph is ready, and a controller that drove against the hand '
          'would kick the robot at the release; the default is the sim\'s default '
          'release_time; 0 = arm at once', 's (sim time)', range=(0.0, 1.0e6)),
    Param('control_period', core.DEFAULT_CONTROL_PERIOD, 'sample period the discrete LQR is '
          'designed for (the sensor period)', 's', range=(1e-4, 0.1), read_only=True),
    Param('blend_time', core.DEFAULT_BLEND_TIME, 'after a mode switch the output difference '
          'decays linearly over this', 's', range=(0.0, 5.0)),
    Param('pending_timeout', answering.DEFAULT_PENDING_TIMEOUT, 'an estimate waiting for its '
          'joint state longer than this is computed with the newest joint state',
          's (wall clock)', range=(0.001, 1.0), read_only=True),
    Param('estimate_timeout', answering.DEFAULT_ESTIMATE_TIMEOUT, 'before the estimator\'s '
          'first /imu/data, a joint state waiting longer than this for it is answered without '
          'an estimate (the first sample; below the sim\'s lockstep_timeout)',
          's (wall clock)', range=(0.001, 10.0), read_only=True),
    Param('watchdog_period', 0.01, 'period of the sim-time watchdog', 's',
          range=(0.001, 1.0), read_only=True),
    Param('status_period', 0.2, 'period of /balance_controller/status', 's (wall clock)',
          range=(0.01, 10.0), read_only=True),
    Param('lqr.q_diag', [float(q) for q in core.DEFAULT_LQR_Q_DIAG], 'LQR state weights '
          'diag(Q) for [x, x_dot, theta, theta_dot] in SI units (report: Q = C\'C = I)',
          range=(0.0, math.inf), length=4),
    Param('lqr.r', float(core.DEFAULT_LQR_R), 'LQR input weight R (report: 1)', '1/V^2',
          range=(1e-6, 1e6), positive=True),
    Param('lqr.discrete', core.DEFAULT_LQR_DISCRETE, 'true: discrete LQR at control_period '
          '(ZOH); false: continuous LQR', read_only=True),
    Param('speed_source', core.DEFAULT_SPEED_SOURCE, 'state used by the controllers: "observer" '
          '(travel, speed and tilt from the model, applied voltage, encoder angle and the '
          'estimate with its offsets removed) or "encoder" (estimated tilt, encoder speed)',
          choices=core.SPEED_SOURCES),
    Param('latency_compensation', core.DEFAULT_LATENCY_COMPENSATION, 'carry the state '
          'forward by the estimate\'s age (node clock minus sample stamp) with the model and '
          'the commands sent meanwhile (docs/control.md, "Latency"); 0 in lockstep'),
    Param('command_gate', DEFAULT_COMMAND_GATE, 'the observer takes the newest command as '
          'acting unless the measured rate misses its prediction by more than this and the '
          'voltage acting before explains the rate better (a stalled command path, docs/'
          'control.md "Latency"); 0 = always taken', 'rad/s', range=(0.0, 100.0),
          read_only=True),
    Param('lqr_gain', [], 'LQR gain K to run instead of the designed one, u = -K x, V per '
          '[m, m/s, rad, rad/s], 4 numbers (e.g. the report\'s [1.0, 0.1129, -37.7177, '
          '-1.4959]); empty (default) = designed from lqr.q_diag/lqr.r', type='any',
          check=gain_shape_problem, yaml=False),
    Param('allow_unstable_gain', False, 'accept an lqr_gain that does not stabilise the model '
          '(closed loop, also with one period of delay); false: such a gain is refused with the '
          'reason', yaml=False),
    *(Param(f'pid.{key}', float(core.DEFAULT_PID[key]), f'PID {text}', unit, range=(0.0, high))
      for key, (text, unit, high) in _PID_DOC.items()),
), validate=_controller_problem)




class BalanceControllerNode(Node):
    """The ``balance_controller`` node (see module docstring)."""

    def __init__(self, mode: str = 'lqr', **kwargs):
        super().__init__('balance_controller', **kwargs)
        self._params = NodeParameters(self, PARAMS.with_defaults({'mode': mode}),
                                      self._apply_parameters)
        self.robot = declare_robot_params(self)
        values = self._params.values
        node_clock = self.get_clock()
        self.ctrl = BalanceController(
            self.robot, mode=values['mode'], limits=_limits(values),
            pid_gains=_pid_values(values), lqr_q_diag=values['lqr.q_diag'],
            lqr_r=values['lqr.r'], control_period=values['control_period'],
            lqr_discrete=values['lqr.discrete'], blend_time=values['blend_time'],
            speed_source=values['speed_source'],
            latency_compensation=values['latency_compensation'],
            clock=lambda: clock_ns(node_clock) * 1e-9,
            command_gate=values['command_gate'] or math.inf)
        gain = self._gain_list(values['lqr_gain'])
        problem = self._gain_danger(gain, values['allow_unstable_gain'])
        if problem:
            raise ValueError(f'balance_controller: {problem}')
        self.ctrl.set_lqr_gain(gain)
        self._lqr_gain = gain
        self.values = values

        # Answering state: the rule (bb_control.answering), its counters beside the node's.
        self.rule = AnswerRule(self.ctrl, pending_timeout=values['pending_timeout'],
                               estimate_timeout=values['estimate_timeout'], note=self._note)
        self._warned = {}
        self.counters = collections.Counter()
        self._bad_reported = 0                            # bad joint states on /diagnostics

        reliable1 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(Float64MultiArray, '/wheel_pwm', reliable1)
        self._label = [MultiArrayDimension(label=self.get_name(), size=2, stride=2)]
        self.status_pub = self.create_publisher(String, '/balance_controller/status', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.episode = episodes.EpisodeTracker()
        episodes.subscribe(self, self._on_episode)
        self._imu_sub = self.create_subscription(Imu, '/imu/data', self._on_imu,
                                                 qos_profile_sensor_data)
        self.create_subscription(JointState, '/joint_states', self._on_joints,
                                 qos_profile_sensor_data)
        self._ready = ReadyPublisher(self)
        self._ready.update(False, 0, 'waiting for estimates on /imu/data and /joint_states')
        self.watchdog = self.create_timer(values['watchdog_period'], self._on_watchdog)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # the wall timeouts' check, running only while an input waits on one (rule.waits():
        # armed and cancelled by _send), not a needless 200 Hz wake-up of the executor
        self.pending_timer = self.create_timer(
            min(0.005, values['pending_timeout'] / 2), self._on_pending_timer, clock=steady)
        self.pending_timer.cancel()
        self._pending_armed = False
        self.status_timer = self.create_timer(values['status_period'], self._publish_status,
                                              clock=steady)
        K = ', '.join(f'{k:.4g}' for k in self.ctrl.K)
        kind = (f'discrete at {values["control_period"]} s' if values['lqr.discrete']
                else 'continuous')
        self.get_logger().info(
            f'balance_controller: mode {self.ctrl.mode}; LQR K = [{K}] V per (m, m/s, rad, '
            f'rad/s), {kind}; PID kp {values["pid.kp"]} ki {values["pid.ki"]} '
            f'kd {values["pid.kd"]} k_x {values["pid.k_x"]} k_v {values["pid.k_v"]}')

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _gain_list(value) -> list:
        return [] if value is None else [float(v) for v in value]

    def _gain_danger(self, gain: list, allowed: bool) -> str | None:
        """Why a given gain is refused as dangerous (None: it is safe, or allowed)."""
        if not gain:
            return None
        problem = core.gain_problem(self.robot, gain, self.ctrl.control_period)
        if problem is None:
            return None
        if allowed:
            self.get_logger().warning(f'{problem}: accepted (allow_unstable_gain)')
            return None
        return f'{problem}; set allow_unstable_gain true to run it anyway'

    def _apply_parameters(self, new: dict, changed: dict) -> str | None:
        """NodeParameters' apply: refuse a dangerous gain or an LQR design that fails, else
        take the checked values into use (a mode switch is bumpless)."""
        gain = self._gain_list(new['lqr_gain'])
        if 'lqr_gain' in changed:
            problem = self._gain_danger(gain, new['allow_unstable_gain'])
            if problem:
                return problem
        try:
            if (new['lqr.q_diag'] != self.values['lqr.q_diag']
                    or new['lqr.r'] != self.values['lqr.r']):
                self.ctrl.set_lqr_weights(new['lqr.q_diag'], new['lqr.r'])
        except ValueError as exc:
            return str(exc)
        if gain != self._lqr_gain:
            self.ctrl.set_lqr_gain(gain)
            self._lqr_gain = gain
            self.get_logger().info(
                f'lqr gain -> {self.ctrl.K.tolist()} ('
                f'{"given" if gain else "designed"}, '
                f'{"stabilises" if self.ctrl.lqr_gain_stable() else "does NOT stabilise"} '
                f'the model)')
        self.ctrl.set_limits(_limits(new))
        if any(new[k] != self.values[k] for k in _PID_KEYS):
            self.ctrl.set_pid_gains(_pid_values(new))
        self.ctrl.blend_time = float(new['blend_time'])
        self.ctrl.latency_compensation = bool(new['latency_compensation'])
        if new['speed_source'] != self.ctrl.speed_source:
            self.ctrl.speed_source = new['speed_source']
            self.ctrl.observer.reset()
        if new['mode'] != self.ctrl.mode:
            self.ctrl.set_mode(new['mode'])
            self.get_logger().info(f'mode -> {new["mode"]} (bumpless)')
        self.values = new
        self._publish_status()
        return None

    # ------------------------------------------------------------------ answering
    def _send(self, answers) -> None:
        """Publish the rule's answers in order, each after ``~/ready`` as of its sample; then
        arm the wall timeouts' timer if an input waits on one, else cancel it."""
        for a in answers:
            if a.t_ns is not None:
                self._ready.update(a.ready, a.t_ns, 'ready to balance' if a.ready else
                                   f'motors off: {a.reason or "no input"}')
            self._publish(a.duty)
        waits = self.rule.waits()
        if waits != self._pending_armed:
            self._pending_armed = waits
            if waits:
                self.pending_timer.reset()     # the first check one timer period from now
            else:
                self.pending_timer.cancel()

    def _publish(self, duty: float) -> None:
        msg = _new_command()
        msg.layout.dim = self._label          # the sender, for the sim's arbitration
        msg.data = [float(duty), float(duty)]
        self.pub.publish(msg)
        self.rule.sent(clock_ns(self.get_clock()))
        self.counters['published'] += 1

    def _note(self, kind: str, text: str) -> None:
        if kind == 'reset':
            self.get_logger().info(text)
        else:
            self._warn(kind, text)

    def destroy_node(self):
        """Motors to zero on the way out (shutdown, SIGINT, SIGTERM, the launcher's death): a
        last ``[0, 0]``, labelled as every command (so the sim's arbitration takes it), waited
        for at most STOP_ACK_WAIT s to be acknowledged."""
        from rclpy.duration import Duration
        try:
            if self.context.ok():
                self._publish(0.0)
                self.pub.wait_for_all_acked(Duration(seconds=STOP_ACK_WAIT))
        except Exception:  # noqa: BLE001 - stopping must go on whatever the middleware says
            pass
        return super().destroy_node()

    def _on_episode(self, ep) -> None:
        number = self.episode.number
        if not self.episode.heard(ep):
            self._ready.episode = ep.number      # the first heard: no restart, say which
            if number is None and self._ready.state is not None:
                st = self._ready.state
                self._ready.update(st.ready, st.stamp_ns, st.message)
            return
        self.get_logger().info(f'sim episode {ep.number} ({ep.reason}) from '
                               f'{ep.start_ns * 1e-9:.3f} s: restarting')
        self.counters['episodes'] += 1
        self.rule.restart()
        self._ready.episode = ep.number
        self._ready.update(False, ep.start_ns, f'new episode {ep.number}: waiting for estimates')

    def _old(self, t_ns: int) -> bool:
        """An input from before the current episode (in flight at a reset): dropped."""
        if self.episode.is_old(t_ns):
            self.counters['dropped_old_episode'] += 1
            return True
        return False

    def _on_imu(self, msg: Imu) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        if self._old(t_ns):
            return
        self.counters['imu'] += 1
        theta = imu_pitch(msg)            # None: no estimate of this sample (REP-145)
        estimate = None if theta is None else (theta, float(msg.angular_velocity.y))
        self._send(self.rule.on_estimate(t_ns, estimate, time.monotonic()))

    def _on_joints(self, msg: JointState) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        self.counters['joint_states'] += 1
        bad = joint_state_error(msg.name, msg.position, msg.velocity)
        if bad:
            # dropped before it can answer a stamp: the sample is answered by the estimate
            # with the newest good joint state, or by the watchdog if none come
            self.counters['malformed_joint_states_' + bad] += 1
            self.counters['malformed_joint_states'] += 1
            self._warn('joint_states', f'dropped a /joint_states ({bad.replace("_", " ")}): '
                                       f'{self.counters["malformed_joint_states"]} so far')
            return
        if self._old(t_ns):
            return
        phi, phi_dot = wheel_means(msg.name, msg.position, msg.velocity)
        # with an estimator connected a joint state waits for its /imu/data (the start-up in
        # step); with none it is answered [0, 0] at once
        connected = self._imu_sub.get_publisher_count() > 0
        self._send(self.rule.on_joint_states(t_ns, phi, phi_dot, time.monotonic(), connected))

    def _on_pending_timer(self) -> None:
        self._send(self.rule.on_wall_time(time.monotonic()))

    def _on_watchdog(self) -> None:
        answer = self.rule.on_sim_time(clock_ns(self.get_clock()))
        if answer is not None:
            self._send([answer])

    def _warn(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(kind, -math.inf) > WARN_PERIOD:
            self._warned[kind] = now
            self.get_logger().warning(text)

    def _publish_status(self) -> None:
        st = self.ctrl.status()
        st['counters'].update(self.rule.counters)
        st['counters'].update(self.counters)
        newest = self.rule.newest_est_ns
        st['newest_estimate_stamp'] = None if newest is None else newest * 1e-9
        st['episode'] = self.episode.number
        msg = String()
        msg.data = json.dumps(st, sort_keys=True)
        self.status_pub.publish(msg)
        self._publish_diagnostics(st)

    def _publish_diagnostics(self, st: dict) -> None:
        """The status's counters on /diagnostics (WARN while motors are off or inputs were bad)."""
        counters = st['counters']
        bad = counters.get('malformed_joint_states', 0)
        new_bad = bad - self._bad_reported
        self._bad_reported = bad
        status = DiagnosticStatus(name=self.get_fully_qualified_name())
        status.level = DiagnosticStatus.WARN if st['motors_cut'] or new_bad else \
            DiagnosticStatus.OK
        status.message = ('balancing' if not st['motors_cut'] else
                          f'motors off: {st["cut_reason"]}')
        if new_bad:
            status.message += f'; {new_bad} bad /joint_states dropped'
        status.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(counters.items())]
        status.values += [KeyValue(key='mode', value=st['mode']),
                          KeyValue(key='armed', value=str(st['armed']).lower()),
                          KeyValue(key='episode', value=str(st['episode']))]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.diag_pub.publish(msg)


def lqr_component(**kwargs) -> BalanceControllerNode:
    """The node of ``lqr_node`` (a component: bb_bringup.container builds it by this name)."""
    return BalanceControllerNode(mode='lqr', **kwargs)


def pid_component(**kwargs) -> BalanceControllerNode:
    """The node of ``pid_node`` (a component, as :func:`lqr_component`)."""
    return BalanceControllerNode(mode='pid', **kwargs)


def main_lqr(args=None):
    """``ros2 run bb_control lqr_node``: the controller starting in mode lqr."""
    import sys
    sys.exit(run_node(lqr_component, args))


def main_pid(args=None):
    """``ros2 run bb_control pid_node``: the controller starting in mode pid."""
    import sys
    sys.exit(run_node(pid_component, args))
