"""The tilt estimator node shared by ``kalman_node`` and ``complementary_node``.

A thin shell around a pure filter (:mod:`bb_kalman.tilt_kalman` or :mod:`bb_kalman.complementary`)
driven through :class:`bb_kalman.estimator.EstimatorRunner`:

- subscribes ``imu/data_raw`` (sensor_msgs/Imu, sensor-data QoS); ``dt`` from the header stamps;
- publishes ``imu/data`` (sensor_msgs/Imu) for every raw sample with a usable stamp (not one
  dropped as stale or disbelieved, ``stale_stamp``/``bad_stamp``), stamped with the raw
  sample's stamp: with an estimate, the pitch quaternion about +y, bias-corrected rates,
  covariances from the filter, acceleration passed through; without one (start-up, a dropped
  sample, re-initialisation) the REP-145 mark ``orientation_covariance[0] = -1`` and
  ``angular_velocity_covariance[0] = -1`` (identity orientation, zero rates). So a lockstep
  controller hears about every sample and answers it in step;
- publishes, for each estimate only: ``tilt`` (std_msgs/Float64, rad) and ``~/gyro_bias``
  (std_msgs/Float64, rad/s, the filter's estimate of the y gyro bias), after ``imu/data``;
- publishes ``~/ready`` (bb_common.readiness: latched, OK once the start-up is over, WARN with
  what it waits for: calibrating, or a body that moves or lies beyond ``init_max_tilt``);
- publishes a ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` once a second (status name
  = the node's full name): counters of received, dropped and re-initialised samples, bias, state.

- subscribes ``/sim/episode`` (optional, :mod:`bb_common.episode`): a new sim episode (a
  reset) restarts the start-up as at the node's start, says not-ready with the episode number,
  and drops the samples stamped before the episode's start (``dropped_old_episode``).

Nothing but the marked ``imu/data`` is published before the start-up is over. Topic names are relative
and the bias topic is private, so two estimators run side by side with remaps, e.g.
``-r __node:=tilt_cf -r /tilt:=/tilt_cf -r /imu/data:=/imu/data_cf``.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.clock import Clock, ClockType
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray

from bb_common import episode as episodes
from bb_common.joint_states import REASONS as JOINT_STATE_REASONS
from bb_common.joint_states import joint_state_error, wheel_means
from bb_common.fresh import factory
from bb_common.node_params import NodeParameters
from bb_common.quaternion import NO_ESTIMATE, quaternion_from_pitch
from bb_common.readiness import ReadyPublisher
from bb_common.stamps import clock_ns, stamp_ns
from bb_common.throttled_log import ThrottledLogger

from bb_kalman.complementary import ComplementaryTilt
from bb_kalman.joint_match import JointMatcher
from bb_kalman.estimator import (
    COUNTER_NAMES, EV_BAD_STAMP, EV_FREEFALL, EV_GAP, EV_NONFINITE, EV_OUTPUT, EV_REINIT_BACK,
    EV_REINIT_GAP, EV_SATURATED, EV_STALE, EstimatorRunner)
from bb_kalman.model_kalman import COUNTER_NAMES as MODEL_COUNTERS
from bb_kalman.model_kalman import ModelKalman, ModelKalmanNoise, mean_duty
from bb_kalman.settings import NODE_NAME, PARAMS
from bb_kalman.tilt_kalman import TiltKalman

_new_imu, _new_float64 = factory(Imu), factory(Float64)   # = Imu(), Float64(), faster
DEFAULT_FRAME = 'imu_link'
UNKNOWN_VARIANCE = 1.0e6
"""rad^2: variance given to roll and yaw, which this 1-axis filter does not estimate (REP-145)."""
WARN_THROTTLE = 2.0   # s between repeated warnings of one kind
DIAGNOSTICS_PERIOD = 1.0   # s

# parameter name -> attribute of the filter it sets at run time
_KALMAN_TUNING = {'q_angle': 'q_angle', 'q_bias': 'q_bias', 'r_measure': 'r', 'p0': 'p0'}
# parameters of the model filter: stated figures (ModelKalmanNoise fields) and attributes
_MODEL_NOISE = ('accel_noise_density', 'gyro_noise_density', 'bias_walk',
                'encoder_counts_per_rev', 'voltage_sigma', 'force_density')
_MODEL_TUNING = {'gate': float, 'max_rejections': int, 'command_timeout': float,
                 'command_delay': float}
# the robot's drive train (bb_description.drive_train), ModelKalman.set_drive
_MODEL_DRIVE = ('motor_dead_zone', 'gear_backlash')


def make_filter(kind: str, values: dict, robot=None):
    """The pure filter of ``kind`` ('kalman', 'complementary', 'model') from parameter values.

    ``robot`` (RobotParams) is needed by 'model' only.
    """
    if kind == 'kalman':
        f = TiltKalman(q_angle=values['q_angle'], q_bias=values['q_bias'],
                       r=values['r_measure'], p0=values['p0'],
                       init_samples=values['init_samples'],
                       init_max_rate_std=values['init_max_rate_std'])
    elif kind == 'complementary':
        f = ComplementaryTilt(time_constant=values['time_constant'],
                              init_samples=values['init_samples'],
                              init_max_rate_std=values['init_max_rate_std'])
    elif kind == 'model':
        noise = ModelKalmanNoise(**{k: values[k] for k in _MODEL_NOISE})
        f = ModelKalman(robot, noise=noise, gate=values['gate'],
                        max_rejections=values['max_rejections'],
                        command_timeout=values['command_timeout'],
                        command_delay=values['command_delay'],
                        motor_dead_zone=values['motor_dead_zone'],
                        gear_backlash=values['gear_backlash'],
                        init_samples=values['init_samples'],
                        init_max_rate_std=values['init_max_rate_std'])
    else:
        raise ValueError(f'unknown filter kind {kind!r}: kalman, complementary or model')
    f.init_max_tilt = values['init_max_tilt']
    return f


class EstimatorNode(Node):
    """Tilt estimator node around the filter ``kind`` ('kalman' or 'complementary')."""

    def __init__(self, kind: str, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self._throttled = ThrottledLogger(self.get_logger())
        self._kind = kind
        self._params = NodeParameters(self, PARAMS[kind], self._apply_parameters)
        values = self._params.values
        robot = None
        if kind == 'model':
            from bb_common.robot_ros import declare_robot_params
            robot = declare_robot_params(self)
        self._filter = make_filter(kind, values, robot)
        self._runner = EstimatorRunner(self._filter, values['accel_range_g'],
                                       values['gyro_range_dps'], values['max_gap'],
                                       values['stamp_tolerance'])

        self._tilt_pub = self.create_publisher(Float64, 'tilt', qos_profile_sensor_data)
        self._imu_pub = self.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self._bias_pub = self.create_publisher(Float64, '~/gyro_bias', qos_profile_sensor_data)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._sub = self.create_subscription(Imu, 'imu/data_raw', self._on_imu,
                                             qos_profile_sensor_data)
        self._diag_timer = self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)
        self._ready = ReadyPublisher(self)
        self._ready.update(False, 0, f'waiting for samples on {self._sub.topic_name}')
        self._model = kind == 'model'
        self._joints = JointMatcher()     # encoder readings matched to the IMU samples
        self._pending = None              # (msg, wall time) waiting for its joint state
        self._malformed_joint_states = 0
        self._bad_joint_reasons = dict.fromkeys(JOINT_STATE_REASONS, 0)
        self._bad_commands = 0
        if self._model:
            # what a real robot has besides the IMU: the encoders and the command it sent
            self._js_sub = self.create_subscription(JointState, 'joint_states',
                                                    self._on_joint_states,
                                                    qos_profile_sensor_data)
            cmd_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.RELIABLE)
            self._cmd_sub = self.create_subscription(Float64MultiArray, 'wheel_pwm',
                                                     self._on_command, cmd_qos)
            self._pending_timer = None
            if values['joint_state_wait'] > 0.0:
                self._start_pending_timer()
        self._was_initialised = False
        self._drops_since_report = 0
        self._episode = episodes.EpisodeTracker()
        episodes.subscribe(self, self._on_episode)
        self.get_logger().info(
            f'{kind} tilt estimator: waiting for {values["init_samples"]} stationary samples '
            f'on {self._sub.topic_name}')

    # -- parameters -------------------------------------------------------------------------
    def _apply_parameters(self, values: dict, changed: dict) -> None:
        """Take checked parameter changes into use (NodeParameters' apply: never refuses)."""
        f = self._filter
        for name, value in changed.items():
            if name in _KALMAN_TUNING and self._kind == 'kalman':
                setattr(f, _KALMAN_TUNING[name], float(value))
            elif name == 'time_constant' and self._kind == 'complementary':
                f.time_constant = float(value)
            elif name in _MODEL_NOISE and self._kind == 'model':
                f.set_noise(**{name: value})
            elif name in _MODEL_TUNING and self._kind == 'model':
                setattr(f, name, _MODEL_TUNING[name](value))
            elif name in _MODEL_DRIVE and self._kind == 'model':
                f.set_drive(**{name: float(value)})
            elif name == 'init_samples':
                f.init_samples = int(value)
            elif name == 'init_max_rate_std':
                f.init_max_rate_std = float(value)
            elif name == 'init_max_tilt':
                f.init_max_tilt = float(value)
            elif name == 'max_gap':
                self._runner.max_gap = float(value)
            elif name == 'stamp_tolerance':
                self._runner.stamp_tolerance = float(value)
            elif name == 'joint_state_wait' and self._model:   # read where it is used
                if value > 0.0 and self._pending_timer is None:
                    self._start_pending_timer()
            else:
                continue
            self.get_logger().info(f'{name} set to {value}')
        return None

    # -- data -------------------------------------------------------------------------------
    def _on_joint_states(self, msg: JointState) -> None:
        bad = joint_state_error(msg.name, msg.position, msg.velocity, need_velocity=False)
        if bad:
            self._malformed_joint_states += 1
            self._bad_joint_reasons[bad] += 1
            self._throttled.warning(
                f'ignored a /joint_states sample ({bad.replace("_", " ")}; '
                f'{self._malformed_joint_states} so far)', WARN_THROTTLE)
            return
        t = stamp_ns(msg.header.stamp)
        if self._episode.is_old(t):
            return
        late = self._joints.add(t, wheel_means(msg.name, msg.position)[0])
        if late is not None:            # its sample was stepped without it: use it now
            self._filter.late_wheel_angle(*late)
        if self._pending is not None:
            p = self._pending[0].header.stamp
            if stamp_ns(p) <= t:
                self._flush_pending()

    def _on_command(self, msg: Float64MultiArray) -> None:
        d = msg.data
        if len(d) < 2 or not (math.isfinite(d[0]) and math.isfinite(d[1])):
            self._bad_commands += 1
            self._throttled.warning(
                f'ignored a /wheel_pwm command without 2 finite duties '
                f'({self._bad_commands} so far)', WARN_THROTTLE)
            return
        self._filter.set_command(mean_duty(d))

    def _start_pending_timer(self) -> None:
        """The wall-clock check of a sample waiting for its joint state (only while a wait is
        set: without one no sample waits, and a 200 Hz timer would only cost)."""
        self._pending_timer = self.create_timer(
            0.005, self._on_pending_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_pending_timer(self) -> None:
        if self._pending is not None and \
                time.monotonic() - self._pending[1] > self._params['joint_state_wait']:
            self._flush_pending()

    def _flush_pending(self) -> None:
        msg = self._pending[0]
        self._pending = None
        self._estimate(msg)

    def _on_episode(self, ep) -> None:
        """A sim episode: the first heard is adopted, a new one (a reset) restarts the start-up."""
        restart = self._episode.heard(ep)
        self._ready.episode = ep.number
        if not restart:
            st = self._ready.state                 # say which episode it is in
            self._ready.update(st.ready, st.stamp_ns, st.message)
            return
        self.get_logger().info(f'sim episode {ep.number} ({ep.reason}) from '
                               f'{ep.start_ns * 1e-9:.3f} s: start-up again')
        self._runner.reset()
        self._was_initialised = False
        self._joints.reset()
        self._pending = None
        self._ready.update(False, ep.start_ns, f'new episode {ep.number}: calibrating')

    def _on_imu(self, msg: Imu) -> None:
        if self._episode.is_old(stamp_ns(msg.header.stamp)):
            return                          # in flight at a reset: from the episode before
        if not self._model:
            self._estimate(msg)
            return
        if self._pending is not None:          # the previous sample's joint state never came
            self._flush_pending()
        t = stamp_ns(msg.header.stamp)
        # with joint_state_wait, a sample waits for the joint state of its stamp while they flow
        if self._params['joint_state_wait'] > 0.0 and not self._joints.has(t) and \
                self._joints.flowing(t, int(self._filter.command_timeout * 1e9)):
            self._pending = (msg, time.monotonic())
        else:
            self._estimate(msg)

    def _estimate(self, msg: Imu) -> None:
        stamp = msg.header.stamp
        if self._model:
            reading = self._joints.for_sample(stamp_ns(stamp))
            if reading is not None:
                self._filter.set_wheel_angle(*reading)
        g = msg.angular_velocity
        a = msg.linear_acceleration
        runner = self._runner
        if not runner.process(stamp_ns(stamp), (g.x, g.y, g.z), (a.x, a.y, a.z),
                              clock_ns(self.get_clock())):
            self._report(runner.last_event, stamp)
            f = self._filter
            if not f.initialised:
                self._ready.update(False, stamp_ns(stamp), f.waiting or (
                    f'calibrating: {f.init_samples} still samples (tilt within '
                    f'{math.degrees(f.init_max_tilt):.0f} deg)'))
            if runner.stamp_usable:
                self._publish_no_estimate(msg)
            return
        f = self._filter
        self._ready.update(True, stamp_ns(stamp), 'estimating')
        if runner.last_event == EV_GAP:
            self._throttled.warning(
                f'coasted over a gap in the samples before t={stamp_ns(stamp) * 1e-9:.4f} s '
                f'({runner.counters["gaps"]} so far)', WARN_THROTTLE)
        theta = f.angle
        var = f.angle_variance
        if not (math.isfinite(theta) and math.isfinite(f.bias) and math.isfinite(var)):
            # Cannot happen with finite input and positive tuning; never publish it if it does.
            self.get_logger().error(f'filter state not finite (theta={theta}, bias={f.bias}); '
                                    're-initialising')
            runner.reset()
            self._publish_no_estimate(msg)
            return
        if runner.last_event != EV_OUTPUT:
            self._report(runner.last_event, stamp)
        if not self._was_initialised:
            self._was_initialised = True
            self.get_logger().info(
                f'initialised from {f.init_count} samples: tilt {theta:.4f} rad, '
                f'gyro bias ({runner.bias_x:.5f}, {f.bias:.5f}, {runner.bias_z:.5f}) rad/s')

        out = _new_imu()
        out.header.stamp = stamp
        out.header.frame_id = msg.header.frame_id or DEFAULT_FRAME
        (out.orientation.x, out.orientation.y, out.orientation.z,
         out.orientation.w) = quaternion_from_pitch(theta)
        out.orientation_covariance = [UNKNOWN_VARIANCE, 0.0, 0.0,
                                      0.0, var, 0.0,
                                      0.0, 0.0, UNKNOWN_VARIANCE]
        out.angular_velocity.x = runner.rate_x
        out.angular_velocity.y = runner.rate_y
        out.angular_velocity.z = runner.rate_z
        cov = msg.angular_velocity_covariance
        if cov[0] != -1.0:
            cov = list(cov)
            cov[4] += f.bias_variance            # the corrected rate inherits the bias's variance
        out.angular_velocity_covariance = cov
        out.linear_acceleration = a
        out.linear_acceleration_covariance = msg.linear_acceleration_covariance
        self._imu_pub.publish(out)
        tilt, bias = _new_float64(), _new_float64()
        tilt.data, bias.data = theta, f.bias
        self._tilt_pub.publish(tilt)
        self._bias_pub.publish(bias)

    def _publish_no_estimate(self, raw: Imu) -> None:
        """``imu/data`` of a raw sample without an estimate (REP-145: no orientation, no rate)."""
        out = _new_imu()
        out.header.stamp = raw.header.stamp
        out.header.frame_id = raw.header.frame_id or DEFAULT_FRAME
        out.orientation.w = 1.0
        out.orientation_covariance[0] = NO_ESTIMATE
        out.angular_velocity_covariance[0] = NO_ESTIMATE
        a = raw.linear_acceleration
        if math.isfinite(a.x) and math.isfinite(a.y) and math.isfinite(a.z):
            out.linear_acceleration = a
            out.linear_acceleration_covariance = raw.linear_acceleration_covariance
        else:
            out.linear_acceleration_covariance[0] = NO_ESTIMATE
        self._imu_pub.publish(out)

    def _report(self, event: str, stamp) -> None:
        c = self._runner.counters
        t = stamp.sec + stamp.nanosec * 1e-9
        if event in (EV_NONFINITE, EV_SATURATED, EV_FREEFALL, EV_STALE, EV_BAD_STAMP):
            self._drops_since_report += 1
            self._throttled.warning(f'dropped a {event} sample at t={t:.4f} s '
                                    f'({c["dropped_" + event]} so far)', WARN_THROTTLE)
        elif event in (EV_REINIT_GAP, EV_REINIT_BACK):
            self._was_initialised = False
            what = 'a stamp gap in the start-up' if event == EV_REINIT_GAP else 'time jumping back'
            self._throttled.warning(f're-initialising after {what} at t={t:.4f} s '
                                    f'({c[event]} so far)', WARN_THROTTLE)

    def _publish_diagnostics(self) -> None:
        f = self._filter
        runner = self._runner
        status = DiagnosticStatus()
        status.name = self.get_fully_qualified_name()
        status.hardware_id = DEFAULT_FRAME
        if not f.initialised:
            status.level = DiagnosticStatus.WARN
            status.message = f'initialising ({f.init_count}/{f.init_samples} samples)'
        elif self._drops_since_report:
            status.level = DiagnosticStatus.WARN
            status.message = f'{self._drops_since_report} samples dropped in the last period'
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'estimating'
        self._drops_since_report = 0
        values = [('filter', self._kind), ('initialised', str(f.initialised).lower())]
        values += [(k, str(runner.counters[k])) for k in COUNTER_NAMES]
        values.append(('init_restarts', str(f.init_restarts)))
        values += [('episode', str(self._episode.number)),
                   ('episode_restarts', str(self._episode.restarts)),
                   ('dropped_old_episode', str(self._episode.old_samples))]
        if self._model:
            values += [(k, str(f.counters[k])) for k in MODEL_COUNTERS]
            values += [('ignored_joint_states_' + k, str(v))
                       for k, v in self._bad_joint_reasons.items()]
            values += [('ignored_joint_states', str(self._malformed_joint_states)),
                       ('ignored_commands', str(self._bad_commands)),
                       ('voltage', f'{f.voltage:.4g}')]
        if f.initialised:
            values += [('tilt', f'{f.angle:.6g}'), ('gyro_bias_y', f'{f.bias:.6g}'),
                       ('gyro_bias_x', f'{runner.bias_x:.6g}'),
                       ('gyro_bias_z', f'{runner.bias_z:.6g}'),
                       ('tilt_variance', f'{f.angle_variance:.6g}')]
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._diag_pub.publish(msg)
