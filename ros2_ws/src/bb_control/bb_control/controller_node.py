"""Node ``balance_controller``: the balance controller between the estimate and the motors.

A thin shell around :class:`bb_control.controller.BalanceController`. ``lqr_node`` and
``pid_node`` start the same node in mode ``lqr`` / ``pid``; ``mode`` can be changed at run time
(bumpless).

Inputs: ``/imu/data`` (orientation -> tilt = pitch about +y; ``angular_velocity.y`` = the
bias-corrected tilt rate) and ``/joint_states`` (mean angle and speed of ``left_wheel_joint`` and
``right_wheel_joint``, relative to the body), both with the sensor-data QoS. Output:
``/wheel_pwm`` ``[left, right]`` duty in [-1, 1] (reliable, keep last 1) and a JSON status on
``/balance_controller/status`` (std_msgs/String).

Answering rules (each sample stamp is answered at most once, so lockstep is deterministic):

- ``/imu/data`` stamp t: ignored if t was answered. If a ``/joint_states`` with stamp >= t is
  there, compute with the joint state of stamp t (or the newest) and publish; else t is pending;
- ``/joint_states`` stamp t: a pending estimate with stamp <= t is computed and published now.
  Else, if t is not answered yet: with the newest estimate older than ``input_timeout``
  publish [0, 0] (``stale estimate``); with no estimate ever, publish [0, 0] (``no estimate``)
  once the estimator said it skipped t, or at once when no estimator that reports skipped
  samples is connected (one that never comes within ``skip_timeout`` wall seconds, e.g. for
  the IMU's first sample, which the IMU node does not publish, is answered anyway); if
  the estimator skipped t after its start-up (a dropped sample), answer with the newest
  estimate held;
- ``/tilt_estimator/skipped`` stamp t (the estimator will publish no estimate of t): if the
  joint state of t is there and t not answered, answer it as above. This keeps the start-up
  in step too: during the estimator's calibration every sample is answered only after the
  estimator has taken it, so no sample overtakes the slower IMU -> estimator chain;
- a pending estimate older than ``pending_timeout`` (wall clock) is computed with the newest
  joint state;
- a sim-time watchdog publishes [0, 0] when the newest estimate is older than
  ``input_timeout`` and neither a joint state arrived nor a command was published for
  ``input_timeout`` (sim time): while joint states flow, their zero answers are the cut, and no
  extra message can be mistaken by a lockstep sim for the answer to a later sample.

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
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, String

from bb_common import episode as episodes
from bb_common.joint_states import joint_state_error
from bb_common.node_params import NodeParameters
from bb_common.node_runtime import run_node
from bb_common.parameters import Param, ParamTable
from bb_common.quaternion import pitch_from_quaternion
from bb_common.readiness import ReadyPublisher
from bb_common.robot_ros import declare_robot_params
from bb_common.stamps import stamp_ns

from bb_control import controller as core
from bb_control.controller import MODES, BalanceController, SafetyLimits
from bb_control.pid import PidGains

WHEEL_JOINTS = ('left_wheel_joint', 'right_wheel_joint')
RESET_JUMP_NS = 1_000_000_000      # a stamp this much older than the newest = sim reset
WARN_PERIOD = 5.0                  # s between repeated warnings of one kind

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
    Param('pending_timeout', 0.02, 'an estimate waiting for its joint state longer than this is '
          'computed with the newest joint state', 's (wall clock)', range=(0.001, 1.0),
          read_only=True),
    Param('skip_timeout', 0.5, 'before the first estimate, a joint state waits this long for '
          'the estimator\'s word that it skipped the sample, then is answered [0, 0] anyway',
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


def wheel_mean(msg: JointState):
    """(mean angle, mean speed) of the two wheel joints of a JointState; NaN if missing."""
    try:
        idx = [list(msg.name).index(j) for j in WHEEL_JOINTS]
        pos = sum(msg.position[i] for i in idx) / 2.0
        vel = sum(msg.velocity[i] for i in idx) / 2.0
    except (ValueError, IndexError):
        return math.nan, math.nan
    return float(pos), float(vel)


class BalanceControllerNode(Node):
    """The ``balance_controller`` node (see module docstring)."""

    def __init__(self, mode: str = 'lqr', **kwargs):
        super().__init__('balance_controller', **kwargs)
        self._params = NodeParameters(self, PARAMS.with_defaults({'mode': mode}),
                                      self._apply_parameters)
        self.robot = declare_robot_params(self)
        values = self._params.values
        self.ctrl = BalanceController(
            self.robot, mode=values['mode'], limits=_limits(values),
            pid_gains=_pid_values(values), lqr_q_diag=values['lqr.q_diag'],
            lqr_r=values['lqr.r'], control_period=values['control_period'],
            lqr_discrete=values['lqr.discrete'], blend_time=values['blend_time'],
            speed_source=values['speed_source'])
        gain = self._gain_list(values['lqr_gain'])
        problem = self._gain_danger(gain, values['allow_unstable_gain'])
        if problem:
            raise ValueError(f'balance_controller: {problem}')
        self.ctrl.set_lqr_gain(gain)
        self._lqr_gain = gain
        self.values = values

        # Answering state.
        self._answered = collections.deque(maxlen=256)   # stamps (ns) answered, in order
        self._answered_set: set[int] = set()
        self._joints = collections.OrderedDict()          # stamp ns -> (phi, phi_dot)
        self._newest_js_ns: int | None = None
        self._newest_est_ns: int | None = None
        self._pending = None                              # (stamp ns, theta, theta_dot, wall)
        self._newest_est = None                           # (theta, theta_dot) of the newest
        self._skipped = collections.OrderedDict()         # stamp ns -> why (from the estimator)
        self._blind = None          # (stamp ns, wall) of a joint state waiting for the estimator
        self._last_pub_sim_ns: int | None = None     # node clock (sim time) of the last command
        self._watchdog_cut = False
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
        self.create_subscription(Imu, '/imu/data', self._on_imu, qos_profile_sensor_data)
        self.create_subscription(JointState, '/joint_states', self._on_joints,
                                 qos_profile_sensor_data)
        self._skipped_sub = self.create_subscription(
            Header, '/tilt_estimator/skipped', self._on_skipped, qos_profile_sensor_data)
        self._ready = ReadyPublisher(self)
        self._ready.update(False, 0, 'waiting for estimates on /imu/data and /joint_states')
        self.watchdog = self.create_timer(values['watchdog_period'], self._on_watchdog)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pending_timer = self.create_timer(
            min(0.005, values['pending_timeout'] / 2), self._on_pending_timer, clock=steady)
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
    def _mark_answered(self, t_ns: int) -> None:
        if len(self._answered) == self._answered.maxlen:
            self._answered_set.discard(self._answered[0])
        self._answered.append(t_ns)
        self._answered_set.add(t_ns)

    def _publish(self, duty: float) -> None:
        msg = Float64MultiArray()
        msg.layout.dim = self._label          # the sender, for the sim's arbitration
        msg.data = [float(duty), float(duty)]
        self.pub.publish(msg)
        self._last_pub_sim_ns = self.get_clock().now().nanoseconds
        self.counters['published'] += 1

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
        self._restart()
        self._ready.episode = ep.number
        self._ready.update(False, ep.start_ns, f'new episode {ep.number}: waiting for estimates')

    def _old(self, t_ns: int) -> bool:
        """An input from before the current episode (in flight at a reset): dropped."""
        if self.episode.is_old(t_ns):
            self.counters['dropped_old_episode'] += 1
            return True
        return False

    def _check_reset(self, t_ns: int) -> None:
        newest = max(v for v in (self._newest_est_ns, self._newest_js_ns, -1) if v is not None)
        if newest >= 0 and t_ns < newest - RESET_JUMP_NS:
            self.get_logger().info('sample stamps jumped back in time: sim reset, restarting')
            self.counters['resets'] += 1
            self._restart()

    def _restart(self) -> None:
        """Back to the state at start: nothing answered, no input, the core restarted."""
        self._answered.clear()
        self._answered_set.clear()
        self._joints.clear()
        self._newest_js_ns = None
        self._newest_est_ns = None
        self._newest_est = None
        self._skipped.clear()
        self._pending = None
        self._blind = None
        self._last_pub_sim_ns = None
        self._watchdog_cut = False
        self.ctrl.restart()

    def _compute(self, t_ns: int, theta: float, theta_dot: float, phi: float,
                 phi_dot: float) -> None:
        res = self.ctrl.step(theta, theta_dot, phi, phi_dot, t_ns * 1e-9)
        self._mark_answered(t_ns)
        self._watchdog_cut = False
        self._say_ready(t_ns)
        self._publish(res.duty)
        self.counters['answered'] += 1

    def _on_imu(self, msg: Imu) -> None:
        t_ns = stamp_ns(msg.header.stamp)
        if self._old(t_ns):
            return
        self._check_reset(t_ns)
        self.counters['imu'] += 1
        # The estimate exists even when its stamp was already answered (by a zero while the
        # estimator lagged): count it for the staleness test, so that the next joint state
        # waits for its estimate again and the lockstep graph falls back in step.
        theta = pitch_from_quaternion(msg.orientation)
        theta_dot = float(msg.angular_velocity.y)
        if self._newest_est_ns is None or t_ns > self._newest_est_ns:
            self._newest_est_ns = t_ns
            self._newest_est = (theta, theta_dot)
        if t_ns in self._answered_set:
            self.counters['duplicates'] += 1
            return
        if self._pending is not None:        # an older one still waits: answer it now
            self._answer_pending(use_newest=True)
        if self._newest_js_ns is not None and self._newest_js_ns >= t_ns:
            phi, phi_dot = self._joints.get(t_ns, self._joints[self._newest_js_ns])
            self._compute(t_ns, theta, theta_dot, phi, phi_dot)
        else:
            self._pending = (t_ns, theta, theta_dot, time.monotonic())

    def _answer_pending(self, use_newest: bool) -> None:
        t_ns, theta, theta_dot, _ = self._pending
        self._pending = None
        if t_ns in self._joints:
            phi, phi_dot = self._joints[t_ns]
        elif self._newest_js_ns is not None and (use_newest or self._newest_js_ns >= t_ns):
            phi, phi_dot = self._joints[self._newest_js_ns]
        else:
            phi, phi_dot = math.nan, math.nan       # never any joint state: cut
        self._compute(t_ns, theta, theta_dot, phi, phi_dot)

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
        self._check_reset(t_ns)
        self._joints[t_ns] = wheel_mean(msg)
        while len(self._joints) > 64:
            self._joints.popitem(last=False)
        if self._newest_js_ns is None or t_ns > self._newest_js_ns:
            self._newest_js_ns = t_ns
        if self._pending is not None and self._pending[0] <= t_ns:
            self._answer_pending(use_newest=False)
            return
        if t_ns in self._answered_set:
            return
        stale = (self._newest_est_ns is not None
                 and t_ns - self._newest_est_ns > self.ctrl.limits.input_timeout * 1e9 + 1)
        if stale or t_ns in self._skipped:
            self._answer_without_estimate(t_ns)
        elif self._newest_est_ns is None:
            if self._estimator_reports_skips():
                self._blind = (t_ns, time.monotonic())    # wait for its word (or skip_timeout)
            else:
                self._answer_without_estimate(t_ns)
        # else: the estimate of this stamp, or the estimator's word that it skipped it, is on
        # its way (and answers it when it comes)

    def _estimator_reports_skips(self) -> bool:
        """Whether an estimator that says which samples it skips is connected (ours does; one
        that does not is answered as before: [0, 0] at once while there is no estimate)."""
        return self._skipped_sub.get_publisher_count() > 0

    def _on_skipped(self, msg: Header) -> None:
        t_ns = stamp_ns(msg.stamp)
        if self._old(t_ns):
            return
        self._check_reset(t_ns)
        self.counters['skipped'] += 1
        self._skipped[t_ns] = msg.frame_id
        while len(self._skipped) > 64:
            self._skipped.popitem(last=False)
        if t_ns in self._joints and t_ns not in self._answered_set:
            self._answer_without_estimate(t_ns)

    def _answer_without_estimate(self, t_ns: int) -> None:
        """Answer stamp t, for which no estimate will come: hold the newest estimate while
        it is fresh (a dropped sample), else cut the motors."""
        timeout_ns = self.ctrl.limits.input_timeout * 1e9 + 1
        if self._newest_est is not None and t_ns - self._newest_est_ns <= timeout_ns:
            phi, phi_dot = self._joints[t_ns]
            self.counters['held_estimate'] += 1
            self._compute(t_ns, *self._newest_est, phi, phi_dot)
            return
        reason = 'no estimate' if self._newest_est_ns is None else 'stale estimate'
        self.ctrl.cut(reason)
        self._mark_answered(t_ns)
        self._say_ready(t_ns)
        self._publish(0.0)
        self.counters['zero_' + reason.replace(' ', '_')] += 1

    def _say_ready(self, t_ns: int) -> None:
        """``~/ready`` as of sample ``t_ns`` (before its answer is published)."""
        ctrl = self.ctrl
        self._ready.update(ctrl.ready, t_ns, 'ready to balance' if ctrl.ready else
                           f'motors off: {ctrl.cut_reason or "no input"}')

    def _on_pending_timer(self) -> None:
        if self._blind is not None and \
                time.monotonic() - self._blind[1] > self.values['skip_timeout']:
            t_ns = self._blind[0]
            self._blind = None
            if t_ns not in self._answered_set and self._newest_est_ns is None:
                # the estimator never heard this sample (the IMU's first one, or a link still
                # connecting): answer it, counted
                self.counters['skip_timeouts'] += 1
                self._answer_without_estimate(t_ns)
        if self._pending is not None and \
                time.monotonic() - self._pending[3] > self.values['pending_timeout']:
            self.counters['pending_timeouts'] += 1
            self._answer_pending(use_newest=True)

    def _on_watchdog(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self._newest_est_ns is None:
            return     # before the first estimate the joint-state answers cover it
        if now_ns - self._newest_est_ns <= self.ctrl.limits.input_timeout * 1e9 + 1:
            return
        reason = 'stale estimate'
        # Publish only when joint states stopped too and nothing else was published for
        # input_timeout of sim time: while joint states flow their zero answers are the cut, and
        # an extra zero could be taken by a lockstep sim as the answer to a later sample.
        timeout_ns = self.ctrl.limits.input_timeout * 1e9 + 1
        if self._newest_js_ns is not None and now_ns - self._newest_js_ns <= timeout_ns:
            return
        if self._last_pub_sim_ns is not None and now_ns - self._last_pub_sim_ns <= timeout_ns:
            return
        if not self._watchdog_cut:
            self._warn('stale', f'motors cut: {reason} (newest estimate '
                                f'{(now_ns - self._newest_est_ns) * 1e-9:.3f} s old)')
        self.ctrl.cut(reason)
        self._watchdog_cut = True
        self.counters['watchdog_cuts'] += 1
        self._publish(0.0)

    def _warn(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(kind, -math.inf) > WARN_PERIOD:
            self._warned[kind] = now
            self.get_logger().warning(text)

    def _publish_status(self) -> None:
        st = self.ctrl.status()
        st['counters'].update(self.counters)
        st['newest_estimate_stamp'] = (None if self._newest_est_ns is None
                                       else self._newest_est_ns * 1e-9)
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
