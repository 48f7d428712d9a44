"""``sim`` node: the PyBullet plant on the ROS graph (ground truth, ideal IMU, /clock, /wheel_pwm).

A thin shell around :class:`bb_sim.plant.Plant`. The plant is stepped by one thread of its own
(the "sim thread"); the executor thread only receives commands and service requests, which
the sim thread picks up at its next physics step (real time) or sensor period (lockstep).

Publishes (all stamped with the sim time of the sample, sensor-data QoS): ``/sim/imu``
(sensor_msgs/Imu, frame ``imu_link``: true orientation, body-frame angular velocity and specific
force at the mount point, covariances 0: known exactly), ``/sim/joint_states`` (both wheel
joints, angle and speed relative to the body, effort = torque on the wheel), ``/sim/tilt``
(std_msgs/Float64); ``/clock`` (reliable, keep last 1) and ``/sim/status`` (std_msgs/String,
JSON counters). Subscribes ``/wheel_pwm`` (std_msgs/Float64MultiArray ``[left, right]`` duty,
reliable keep last 1). Services ``/sim/reset`` and ``/sim/push`` (std_srvs/Trigger).

Timing
------
- lockstep: for each sensor period k: publish /clock = t_k, then the samples stamped t_k, wait
  for the first /wheel_pwm received after that (or ``lockstep_timeout`` wall seconds, counted),
  apply it and simulate [t_k, t_k+1]. Before the first sample it waits (up to 20 wall s) until the nodes named in
  ``startup_nodes`` are in the graph and
  /sim/imu and /sim/joint_states have matched subscribers and /wheel_pwm a matched publisher,
  then 0.5 s more for the other nodes' links. Timeouts before
  the first /wheel_pwm ever received (the graph still starting, subscriptions not yet matched)
  are counted apart, as ``lockstep_startup_timeouts``;
- real time: the physics steps are paced to the wall clock times ``rate_factor`` (0: as fast as
  possible) and each /wheel_pwm is applied from the physics step after it arrived. A sim more
  than ``catch_up_limit`` behind the wall clock lets sim time slip instead of catching up in a
  burst of samples (``pace_slips``, ``pace_slipped_s`` in /sim/status; bb_sim.loop_timing.Pacer).

Release: in balance mode the body is held still at ``initial_tilt`` from the start of each
episode until every topic of ``ready_topics`` (default: the estimator's and the controller's
``~/ready``, bb_common.readiness) says ready, then for ``release_time`` more sim seconds
(:class:`bb_sim.episode.ReleaseGate`); ``/sim/status`` says what the hold waits for. With
``wait_for_ready`` false the body is released at ``release_time`` (rig mode always is).

Sim time never runs backwards: ``/sim/reset`` puts the robot back in its initial state (held
for ``release_time`` again, the scheduled push re-armed) and the episode restarts at the present
sim time.
"""

from __future__ import annotations

import json
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger

from bb_common import episode as episodes
from bb_common.fresh import factory
from bb_common.node_params import NodeParameters
from bb_common.parameters import Param, ParamTable
from bb_common.node_runtime import run_node
from bb_common.robot_ros import declare_robot_params
from bb_common.readiness import from_message, ready_qos
from bb_common.stamps import sec_nanosec
from bb_common.throttled_log import ThrottledLogger
from bb_common.wheel_command import wheel_command_error
from bb_description.urdf import IMU_LINK, WHEEL_JOINTS

from bb_sim.episode import Episode, EpisodeSettings, Push, ReleaseGate
from bb_sim.loop_timing import LoopTiming, Pacer, Wake
from bb_sim.motor import DEFAULT_MOTOR_INERTIA
from bb_sim.plant import RIG_PROFILES, Plant, check_rates

MODES = ('balance', 'rig')

_new_clock, _new_imu, _new_joint_state, _new_float64 = (
    factory(Clock), factory(Imu), factory(JointState), factory(Float64))

#: What the release waits for: the estimator's and the controller's readiness.
DEFAULT_READY_TOPICS = ['/tilt_estimator/ready', '/balance_controller/ready']


def _rates_problem(values: dict) -> str | None:
    try:
        check_rates(values['physics_rate'], values['sensor_rate'])
    except ValueError as exc:
        return str(exc)
    return None


#: The sim's parameters (config/sim.yaml holds the same defaults: a test checks).
PARAMS = ParamTable((
    Param('initial_tilt', 0.0, 'tilt at start and after /sim/reset, + leaning forward', 'rad',
          range=(-1.5, 1.5)),
    Param('release_time', 0.3, 'sim time the body is still held at initial_tilt after the '
          'graph is ready (ready_topics), at the start and after /sim/reset', 's',
          range=(0.0, 1.0e6)),
    Param('wait_for_ready', True, 'balance mode: hold the body until every ready_topics topic '
          'says ready, then release_time more; false: release at release_time', read_only=True),
    Param('lockstep', False, 'advance one sensor period only after a /wheel_pwm answered the '
          'last sample (or lockstep_timeout)', read_only=True),
    Param('physics_rate', 1000.0, 'physics steps per second, an integer multiple of sensor_rate',
          'Hz', range=(1.0, 100000.0), read_only=True),
    Param('sensor_rate', 200.0, 'rate of the /sim/* samples', 'Hz', range=(1.0, 10000.0),
          read_only=True),
    Param('seed', 0, 'seed of everything random in the sim', range=(0, 2 ** 31 - 1),
          read_only=True),
    Param('gui', False, 'PyBullet GUI window instead of headless DIRECT mode', read_only=True),
    Param('motor_dead_zone', 0.0, 'duty magnitude below which a motor gets no voltage',
          range=(0.0, 0.99)),
    Param('gear_backlash', 0.0, 'total backlash of each gearbox', 'rad', range=(0.0, 0.5)),
    Param('motor_inertia', DEFAULT_MOTOR_INERTIA, 'rotor-side inertia at the gearbox output, '
          'used with backlash', 'kg m^2', range=(1.0e-9, 1.0e-2)),
    Param('pwm_bits', 0, 'duty quantisation: 0 off, 8 = the Arduino 8-bit PWM', range=(0, 16)),
    Param('rate_factor', 1.0, 'real-time mode: sim seconds per wall second (0: as fast as '
          'possible)', range=(0.0, 1000.0)),
    Param('catch_up_limit', 0.005, 'real time: a sim further behind the wall clock than this '
          'does not catch up (a burst of samples no sensor gives) but lets sim time slip '
          '(counted: pace_slips)', 's, wall clock', range=(0.0001, 10.0), read_only=True),
    Param('lockstep_timeout', 1.0, 'lockstep: wall seconds to wait for /wheel_pwm before '
          'stepping anyway (counted)', range=(0.001, 60.0)),
    Param('command_timeout', 0.1, 'motors to zero when no valid /wheel_pwm for longer than this',
          's, sim time', range=(0.001, 1.0e6)),
    Param('push_time', -1.0, 'episode time of a scheduled push (< 0: none)', 's',
          range=(-1.0, 1.0e6)),
    Param('push_impulse', 0.0, 'horizontal impulse of a push, + forward', 'N s',
          range=(-10.0, 10.0)),
    Param('push_height', 0.15, 'height above the axle where a push acts', 'm', range=(0.0, 1.0)),
    Param('mode', 'balance', 'balance: robot on the ground; rig: axle fixed in the air, tilt '
          'driven through rig_profile', choices=MODES, read_only=True),
    Param('rig_profile', 'sine', 'rig tilt profile', choices=RIG_PROFILES, read_only=True),
    Param('rig_amplitude', 0.1, 'rig tilt amplitude', 'rad', range=(-1.5, 1.5), read_only=True),
    Param('rig_period', 2.0, 'rig profile period', 's', range=(0.01, 1000.0), read_only=True),
    Param('rig_hold', False, 'rig mode: hold still at tilt 0 until release_time (IMU '
          'calibration), then start the profile (false: the profile starts at once)',
          read_only=True),
    Param('duration', 0.0, 'sim seconds after which the node exits with status 0 (0: forever)',
          range=(0.0, 1.0e9)),
    Param('status_period', 1.0, 'sim seconds between /sim/status messages', range=(0.01, 1.0e6)),
    Param('ground_friction', 1.0, 'tyre-ground Coulomb friction coefficient', range=(0.01, 10.0),
          read_only=True),
    Param('fall_angle', 0.785, 'balance mode: a released body tilted beyond this [rad] has '
          'fallen (counted in /sim/status falls)', range=(0.05, 1.5)),
    Param('auto_reset', False, 'balance mode: /sim/reset by itself once the body has lain '
          'beyond fall_angle for auto_reset_delay (counted in auto_resets)'),
    Param('auto_reset_delay', 1.0, 'sim seconds a fallen body lies before an auto-reset', 's',
          range=(0.0, 1.0e6)),
    Param('allow_unsafe', False, 'accept settings that are valid but make the robot fall: '
          'motor_dead_zone above SAFE_DEAD_ZONE, a rate_factor beyond what the graph answers in '
          'time (measured); false: refused with the reason'),
    Param('command_source', 'balance_controller', 'the one sender whose /wheel_pwm drives the '
          'motors: a command labelled layout.dim[0].label == this is taken; one labelled '
          'otherwise is foreign (refused, counted); an unlabelled one is taken only while it is '
          'the only publisher on the topic; empty: every valid command is taken (no '
          'arbitration)', read_only=True),
    Param('ready_topics', DEFAULT_READY_TOPICS, 'balance mode: the body is held until each of '
          'these latched readiness topics (diagnostic_msgs/DiagnosticArray, level OK = ready) '
          'says ready, then for release_time; empty: released at release_time',
          type='string[]', read_only=True),
    Param('startup_nodes', '', 'lockstep: comma-separated names of nodes that must be in the '
          'graph (and matched) before the first sample, e.g. the launcher\'s', read_only=True,
          yaml=False),
    Param('timing_log', '', 'path of a CSV file with, per sample, the monotonic time it was '
          'published and the time of the first /wheel_pwm after it (empty: no file; the same '
          'figures are summarised in /sim/status "loop")', read_only=True, yaml=False),
), validate=_rates_problem)

#: Depth of the /wheel_pwm subscription: a flood of refused commands (10 kHz) must not push the
#: valid ones out of the queue before the executor takes them (keep last 1 did: the robot fell).
COMMAND_QUEUE = 1000
RESET_ACK_WAIT = 5.0   # lockstep: wall s to wait for the ready topics to hear a new episode
RESET_SETTLE = 0.1     # lockstep: wall s more, for the nodes without a ready topic (sensors)

#: A dead zone above this leaves no duty for the small corrections that keep the robot up (the
#: controller's duty for a 1 deg tilt is about 0.08): refused without allow_unsafe.
SAFE_DEAD_ZONE = 0.5
#: A rate_factor above 1 is taken only while the graph's p99 answer latency fits this share of
#: a sample's wall time at that pace (the loop timing of /sim/status).
RATE_MARGIN = 0.8

MOTOR_PARAMETERS = ('motor_dead_zone', 'gear_backlash', 'motor_inertia', 'pwm_bits')
STARTUP_WAIT = 20.0   # lockstep: wall s to wait for a connected graph before stepping anyway
STARTUP_SETTLE = 0.5   # lockstep: wall s more, once connected, for the other nodes' links
END_LINGER = 0.3       # wall s between the last messages at `duration` and the exit


def command_source_error(label: str, source: str, publishers: int) -> str | None:
    """Why a /wheel_pwm labelled ``label`` is not from the configured ``source`` (None: it is).

    The arbitration rule (rclpy does not tell a subscriber which publisher sent a message, so
    the command names its sender in ``layout.dim[0].label``, as ``balance_controller`` does):
    ``source`` empty takes every command; a command labelled ``source`` is taken; one labelled
    otherwise is foreign; an unlabelled one is taken only while ``publishers`` <= 1 nodes
    publish on the topic (nothing to arbitrate: a bridge, a test, ``ros2 topic pub`` alone).
    """
    if not source or label == source:
        return None
    if label:
        return f'sent by {label!r}, not by the command_source {source!r}'
    if publishers <= 1:
        return None
    return (f'unlabelled, and {publishers} nodes publish on the topic: only the command_source '
            f'{source!r} is taken')


def danger(name: str, value, sensor_rate: float, p99_latency_ms: float | None) -> str | None:
    """Why a valid ``value`` of ``name`` is dangerous (None: it is not), refused unless
    ``allow_unsafe``: a dead zone above :data:`SAFE_DEAD_ZONE`; a ``rate_factor`` above 1 at
    which a sample lasts less wall time than the graph's measured p99 answer latency (over
    :data:`RATE_MARGIN`), so the answers come late and the loop runs blind."""
    if name == 'motor_dead_zone' and value > SAFE_DEAD_ZONE:
        return (f'motor_dead_zone {value:g} > {SAFE_DEAD_ZONE:g}: duties below it give no '
                f'voltage, the controller cannot make small corrections')
    if name == 'rate_factor' and value > 1.0 and p99_latency_ms is not None:
        most = RATE_MARGIN * 1000.0 / sensor_rate / p99_latency_ms
        if value > max(1.0, most):
            return (f'rate_factor {value:g}: the graph answers a sample in {p99_latency_ms:.2f} ms '
                    f'(p99, measured), a sample would last {1000.0 / sensor_rate / value:.3f} '
                    f'ms of wall time; this machine holds at most x{max(1.0, most):.2f}')
    return None


def episode_settings(cfg: dict) -> EpisodeSettings:
    """The episode's settings from the node's parameters (``cfg``: name -> value)."""
    pushes = ([Push(cfg['push_time'], cfg['push_impulse'], cfg['push_height'])]
              if cfg['push_time'] >= 0.0 else [])
    rig = ((cfg['rig_profile'], cfg['rig_amplitude'], cfg['rig_period'])
           if cfg['mode'] == 'rig' else None)
    return EpisodeSettings(initial_tilt=cfg['initial_tilt'], release_time=cfg['release_time'],
                           rig=rig, rig_hold=cfg['rig_hold'], pushes=pushes,
                           command_timeout=cfg['command_timeout'], fall_angle=cfg['fall_angle'],
                           auto_reset=cfg['auto_reset'],
                           auto_reset_delay=cfg['auto_reset_delay'])


class SimNode(Node):
    """The simulator node (see module docstring)."""

    failure = None   # set when the sim thread died: main() then exits with status 1

    def __init__(self, **kwargs):
        super().__init__('sim', **kwargs)
        self._throttled = ThrottledLogger(self.get_logger())
        self._params = NodeParameters(self, PARAMS, self._apply_parameters)
        # the sim thread reads cfg; the parameter callback updates it in place
        self.cfg = dict(self._params.values)
        reason = self._unsafe_problem(self.cfg, self.cfg, None)   # no latency measured yet
        if reason:
            raise ValueError(f'sim: {reason}')
        self._startup_nodes = [n for n in self.cfg['startup_nodes'].split(',') if n.strip()]
        ready_topics = list(self.cfg['ready_topics'])
        if self.cfg['mode'] == 'rig' or not self.cfg['wait_for_ready']:
            ready_topics = []
        self._gate = ReleaseGate(self.cfg['release_time'], ready_topics)
        self._gate_lock = threading.Lock()
        self._ready_states = {}          # topic -> the newest bb_common.readiness.Readiness
        timing_log = self.cfg['timing_log']
        self.robot = declare_robot_params(self)

        self.plant = Plant(self.robot, physics_rate=self.cfg['physics_rate'],
                           sensor_rate=self.cfg['sensor_rate'], gui=self.cfg['gui'],
                           dead_zone=self.cfg['motor_dead_zone'],
                           backlash=self.cfg['gear_backlash'], pwm_bits=self.cfg['pwm_bits'],
                           motor_inertia=self.cfg['motor_inertia'],
                           ground_friction=self.cfg['ground_friction'], seed=self.cfg['seed'])
        self.episode = Episode(self.plant, self._gate, episode_settings(self.cfg),
                               note=self._note, lock=self._gate_lock)

        self._create_interfaces(ready_topics)
        self._init_shared_state()
        try:
            self.timing = LoopTiming(timing_log)
        except OSError as exc:
            raise ValueError(f'timing_log {timing_log!r}: {exc}') from exc
        self._thread = threading.Thread(target=self._run, name='sim', daemon=True)
        self._thread.start()
        cfg = self.cfg
        timing = 'lockstep' if cfg['lockstep'] else f'real time x{cfg["rate_factor"]:g}'
        self.get_logger().info(
            f'sim: {cfg["mode"]} mode, {timing}, physics {cfg["physics_rate"]:g} Hz, samples '
            f'{cfg["sensor_rate"]:g} Hz, initial tilt {cfg["initial_tilt"]:g} rad held for '
            f'{cfg["release_time"]:g} s')

    def _create_interfaces(self, ready_topics: list) -> None:
        """The sample messages, publishers, subscriptions and services of the sim."""
        clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               history=HistoryPolicy.KEEP_LAST)
        command_qos = QoSProfile(depth=COMMAND_QUEUE, reliability=ReliabilityPolicy.RELIABLE,
                                 history=HistoryPolicy.KEEP_LAST)
        self._clock_pub = self.create_publisher(Clock, '/clock', clock_qos)
        self._imu_pub = self.create_publisher(Imu, '/sim/imu', qos_profile_sensor_data)
        self._joint_pub = self.create_publisher(JointState, '/sim/joint_states',
                                                qos_profile_sensor_data)
        self._tilt_pub = self.create_publisher(Float64, '/sim/tilt', qos_profile_sensor_data)
        self._status_pub = self.create_publisher(String, '/sim/status', 10)
        self._cmd_sub = self.create_subscription(Float64MultiArray, '/wheel_pwm',
                                                 self._on_wheel_pwm, command_qos)
        self._episode_pub = self.create_publisher(DiagnosticArray, episodes.TOPIC,
                                                  episodes.episode_qos())
        self._ready_subs = [
            self.create_subscription(DiagnosticArray, topic,
                                     lambda msg, topic=topic: self._on_ready(topic, msg),
                                     ready_qos())
            for topic in ready_topics]
        self.create_service(Trigger, '/sim/reset', self._on_reset)
        self.create_service(Trigger, '/sim/push', self._on_push)

    def _init_shared_state(self) -> None:
        """State the executor's callbacks and the sim thread share, and the counters."""
        # Shared with the sim thread (plain attributes: assignments are atomic in CPython).
        self._command_seq = 0            # every /wheel_pwm received, valid or not
        self._wake = Wake()
        self._stop = False
        self._reset_requested = threading.Event()
        self._reset_done = threading.Event()
        self._push_requested = False
        self._motors_dirty = False
        self.counters = {'lockstep_timeouts': 0, 'lockstep_startup_timeouts': 0,
                         'refused_commands': 0, 'invalid_commands': 0, 'foreign_commands': 0,
                         'commands': 0, 'resets': 0, 'reset_ack_timeouts': 0}
        self._last_p99_ms = None         # the newest p99 answer latency of the loop [ms]
        self._pacer: Pacer | None = None  # real-time pacing, from the first sample on
        self._cmd_publishers = (-1, 0)   # (matched /wheel_pwm publishers, nodes among them)
        self._episode = -1               # number of the current episode (0 at the start)
        self._reset_reason = 'reset'
        self._answered_once = False
        self._now_ns = 0                 # sim time of the plant's present state [ns]
        self._last_sample_ns = None

    # -- parameters ----------------------------------------------------------------------------
    def _unsafe_problem(self, values: dict, changed: dict, p99_ms: float | None) -> str | None:
        """Why the ``changed`` values are dangerous, unless ``allow_unsafe`` (see ``danger``)."""
        for name, value in changed.items():
            reason = danger(name, value, values['sensor_rate'], p99_ms)
            if reason and not values['allow_unsafe']:
                return f'{reason}; set allow_unsafe true to run it anyway'
            if reason:
                self.get_logger().warn(f'{reason}: accepted (allow_unsafe)')
        return None

    def _apply_parameters(self, values: dict, changed: dict) -> str | None:
        """NodeParameters' apply: refuse a dangerous change, else hand it to the sim thread."""
        reason = self._unsafe_problem(values, changed, self._last_p99_ms)
        if reason:
            return reason
        self.cfg.update(changed)
        if getattr(self, 'episode', None) is not None:    # not during __init__'s declarations
            self.episode.settings = episode_settings(self.cfg)
        if any(name in MOTOR_PARAMETERS for name in changed):
            self._motors_dirty = True
        return None

    # -- callbacks (executor thread) -------------------------------------------------------------
    def _on_wheel_pwm(self, msg: Float64MultiArray) -> None:
        label = msg.layout.dim[0].label if msg.layout.dim else ''
        source = command_source_error(label, self.cfg['command_source'],
                                      self._command_publisher_nodes())
        if source:
            # not an answer either: a foreign flood must not step a lockstep sim
            self.counters['refused_commands'] += 1
            self.counters['foreign_commands'] += 1
            self._throttled.warning(
                f'/wheel_pwm refused ({source}); {self.counters["foreign_commands"]} foreign '
                f'so far', 1.0)
            return
        self.timing.answered(time.monotonic_ns())
        data = msg.data
        reason = wheel_command_error(data)
        if reason:
            self.counters['refused_commands'] += 1
            self.counters['invalid_commands'] += 1
            self._throttled.warning(
                f'/wheel_pwm refused ({reason}); '
                f'{self.counters["invalid_commands"]} invalid so far, keeping the last valid '
                f'command', 1.0)
        else:
            at = self._pacer.sim_ns_at(time.monotonic()) if self._pacer is not None and \
                not self.cfg['lockstep'] else None
            if at is None:            # lockstep (the next period takes it), or no pace
                self.episode.take_command(data, self._now_ns)
            else:                     # real time: from its moment on the sim's clock
                self.episode.queue_command(data, max(at, self._now_ns))
            self.counters['commands'] += 1
        self._command_seq += 1
        self._answered_once = True
        self._wake.set()

    def _command_publisher_nodes(self) -> int:
        """How many nodes publish /wheel_pwm (the graph is asked again only when the number
        of matched publishers changes: a flood costs no graph query per message)."""
        count = self._cmd_sub.get_publisher_count()
        if count != self._cmd_publishers[0]:
            nodes = {(i.node_namespace, i.node_name)
                     for i in self.get_publishers_info_by_topic(self._cmd_sub.topic_name)}
            self._cmd_publishers = (count, len(nodes))
        return self._cmd_publishers[1]

    def _on_ready(self, topic: str, msg: DiagnosticArray) -> None:
        state = from_message(msg)
        with self._gate_lock:
            self._ready_states[topic] = state
            self._update_gate(topic, state)

    def _update_gate(self, topic: str, state) -> None:
        """One party's readiness into the gate: only for this episode when it names one."""
        if state.episode is not None and state.episode != self._episode:
            self._gate.update(topic, False, 0.0, f'not heard episode {self._episode} yet')
            return
        self._gate.update(topic, state.ready, (state.stamp_ns - self.episode.offset_ns) * 1e-9,
                          state.message)

    def _on_reset(self, request, response):
        self._reset_done.clear()
        self._reset_requested.set()
        self._wake.set()
        done = self._reset_done.wait(timeout=5.0)
        response.success = bool(done)
        response.message = (f'reset to initial tilt {self.cfg["initial_tilt"]:g} rad at sim time '
                            f'{self.episode.offset_ns * 1e-9:.9f} s' if done
                            else 'reset timed out')
        return response

    def _on_push(self, request, response):
        self._push_requested = True
        self._wake.set()
        response.success = True
        response.message = (f'push of {self.cfg["push_impulse"]:g} N s at '
                            f'{self.cfg["push_height"]:g} m queued at sim time '
                            f'{self._now_ns * 1e-9:.3f} s')
        return response

    # -- the sim thread --------------------------------------------------------------------------
    def _note(self, level: str, text: str) -> None:
        """The episode's log lines (a timeout throttled by call site: one line per kind)."""
        if level == 'timeout':
            self._throttled.warning(text, 1.0)
        elif level == 'warn':
            self.get_logger().warn(text)
        else:
            self.get_logger().info(text)

    def _start_episode(self) -> None:
        with self._gate_lock:
            self._gate.reset()
            self._episode += 1
        self.episode.start(self._last_sample_ns)
        self._now_ns = self.episode.offset_ns
        with self._gate_lock:
            for topic, st in self._ready_states.items():
                # a party that follows the episodes must say ready again, in this one; what
                # one that does not (no episode value) said counts from now
                self._update_gate(topic, st)
        reason = 'start' if self._episode == 0 else self._reset_reason
        self._episode_pub.publish(episodes.to_message(
            episodes.Episode(self._episode, self.episode.offset_ns, reason)))

    def _before_period(self) -> None:
        """Requests (reset, motor settings, a push), release and the scheduled pushes, at a
        sensor period boundary."""
        cfg = self.cfg
        if self._reset_requested.is_set():
            self._reset_requested.clear()
            self.counters['resets'] += 1
            self._start_episode()
            self._reset_reason = 'reset'
            self._reset_done.set()
            if cfg['lockstep']:
                self._wait_for_episode_heard()
        if self._motors_dirty:
            self._motors_dirty = False
            self.plant.configure_motors(cfg['motor_dead_zone'], cfg['gear_backlash'],
                                        cfg['pwm_bits'], cfg['motor_inertia'])
        request = None
        if self._push_requested:
            self._push_requested = False
            request = Push(self.plant.t, cfg['push_impulse'], cfg['push_height'])
        self.episode.before_period(request)

    def _wait_for_episode_heard(self) -> None:
        """Lockstep, after a reset: wait until every ready topic that follows the episodes
        (its last message named one) names this one, then RESET_SETTLE s more for the nodes
        without a ready topic, so that every node hears the new episode before its first
        sample (what keeps two lockstep runs with resets identical)."""
        deadline = time.monotonic() + RESET_ACK_WAIT
        while not self._stop:
            with self._gate_lock:
                behind = [t for t, st in self._ready_states.items()
                          if st.episode is not None and st.episode != self._episode]
            if not behind:
                break
            if time.monotonic() > deadline:
                self.counters['reset_ack_timeouts'] += 1
                self.get_logger().warn(f'lockstep: {", ".join(behind)} did not hear episode '
                                       f'{self._episode} within {RESET_ACK_WAIT:g} s')
                break
            time.sleep(0.002)
        end = time.monotonic() + RESET_SETTLE
        while not self._stop and time.monotonic() < end:
            time.sleep(0.005)
        self.episode.clear_command()     # an answer to the last sample before the reset, late

    def _publish_sample(self) -> None:
        """The sample's messages, new ones each time: in a component container a published
        message is handed over to the local subscribers (bb_bringup.intra_process), and one
        still queued there must not change under them (bb_common.fresh makes them cheap)."""
        s = self.plant.sample()
        ns = self._now_ns
        sec, nanosec = sec_nanosec(ns)
        clock = _new_clock()
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        self._clock_pub.publish(clock)
        imu = _new_imu()
        imu.header.frame_id = IMU_LINK
        imu.header.stamp = clock.clock
        o, w, f = s.imu_orientation, s.imu_angular_velocity, s.imu_specific_force
        q = imu.orientation
        q.x, q.y, q.z, q.w = o
        v = imu.angular_velocity
        v.x, v.y, v.z = w
        a = imu.linear_acceleration
        a.x, a.y, a.z = f
        self._imu_pub.publish(imu)
        js = _new_joint_state()
        js.header.stamp = clock.clock
        js.name = list(WHEEL_JOINTS)
        js.position = list(s.wheel_angle)
        js.velocity = list(s.wheel_speed)
        js.effort = list(s.wheel_torque)
        self._joint_pub.publish(js)
        tilt = _new_float64()
        tilt.data = s.tilt
        self._tilt_pub.publish(tilt)
        self._last_sample_ns = ns
        if self.episode.observe(s.tilt) and not self._reset_requested.is_set():
            self._reset_reason = 'auto_reset'
            self._reset_requested.set()

    def _publish_status(self, rtf: float) -> None:
        loop = self.timing.window()
        if loop['p99_ms'] is not None:
            self._last_p99_ms = loop['p99_ms']     # what a rate_factor request is judged by
        status = dict(self.counters)
        status.update(self.episode.counters)
        if self._pacer is not None:
            status.update(pace_slips=self._pacer.slips,
                          pace_slipped_s=round(self._pacer.slipped_s, 6))
        status.update(sim_time=round(self._now_ns * 1e-9, 6),
                      episode_time=round(self.plant.t, 6),
                      real_time_factor=round(rtf, 3), held=self.plant.held,
                      episode=self._episode, auto_reset=self.cfg['auto_reset'],
                      release=self._gate.describe(), released_at=self._released_sim_time(),
                      mode=self.cfg['mode'], lockstep=self.cfg['lockstep'],
                      loop=loop)
        self._status_pub.publish(String(data=json.dumps(status, sort_keys=True)))

    def _released_sim_time(self) -> float | None:
        """Sim time [s] of this episode's release (None while held)."""
        at = self._gate.released_at
        return None if at is None else round(self.episode.offset_ns * 1e-9 + at, 6)

    def _wait_for_answer(self, seq0: int) -> None:
        """Lockstep: wait for the first /wheel_pwm after ``seq0`` (or the wall timeout)."""
        deadline = time.monotonic() + self.cfg['lockstep_timeout']
        while self._command_seq == seq0:
            if self._stop or self._reset_requested.is_set():
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                if not self._answered_once:
                    # the graph is still starting (subscriptions not matched yet)
                    self.counters['lockstep_startup_timeouts'] += 1
                    return
                self.counters['lockstep_timeouts'] += 1
                self._throttled.warning(
                    f'lockstep: no /wheel_pwm within {self.cfg["lockstep_timeout"]:g} s for '
                    f'the sample at {self._now_ns * 1e-9:.3f} s '
                    f'({self.counters["lockstep_timeouts"]} timeouts)', 1.0)
                self._publish_status(0.0)
                return
            self._wake.wait_clear(remaining)

    def _graph_matched(self) -> bool:
        """/sim/imu, /sim/joint_states and /wheel_pwm each matched with at least one peer, and
        every topic of the sim with every peer discovered so far (a subscriber that is known
        but not matched yet would miss the first samples)."""
        pubs = ((self._imu_pub, 1), (self._joint_pub, 1), (self._tilt_pub, 0),
                (self._clock_pub, 0))
        return (all(pub.get_subscription_count() >= max(least, self.count_subscribers(pub.topic_name))
                    for pub, least in pubs)
                and self._cmd_sub.get_publisher_count()
                >= max(1, self.count_publishers('/wheel_pwm')))

    def _wait_for_graph(self, timeout: float = STARTUP_WAIT) -> None:
        """Lockstep: before the first sample, wait until the graph is connected.

        Up to ``timeout`` wall seconds until /sim/imu and /sim/joint_states are matched with all
        their known subscribers and /wheel_pwm with all its known publishers, then STARTUP_SETTLE s more for the links
        between the other nodes: every node then hears the run from its first sample, which
        is what makes two lockstep runs identical.
        """
        deadline = time.monotonic() + timeout
        while not self._stop and time.monotonic() < deadline:
            if set(self._startup_nodes) <= set(self.get_node_names()) and self._graph_matched():
                end = time.monotonic() + STARTUP_SETTLE
                while not self._stop and time.monotonic() < end:
                    time.sleep(0.01)
                return
            time.sleep(0.01)
        if not self._stop:
            self.get_logger().warn(
                f'lockstep: /sim/imu, /sim/joint_states and /wheel_pwm not all connected after '
                f'{timeout:g} s; stepping anyway')

    def _wait_for_ready_links(self, timeout: float = STARTUP_WAIT) -> None:
        """Real time: before the first sample, wait until every readiness topic is connected.

        DDS discovery takes seconds here; a sim that started its clock before it could hear the
        estimator and the controller would learn of their readiness late, and release the body
        after the controller armed (it arms ``arm_delay`` after it became ready, when the hand
        should let go). So sim time starts once each ``ready_topics`` topic has a matched
        publisher (up to ``timeout`` wall seconds, then anyway, with a warning).
        """
        deadline = time.monotonic() + timeout
        next_note = time.monotonic()
        while not self._stop and time.monotonic() < deadline:
            missing = [s.topic_name for s in self._ready_subs if s.get_publisher_count() == 0]
            if not missing:
                return
            if time.monotonic() >= next_note:
                next_note = time.monotonic() + 1.0
                self._status_pub.publish(String(data=json.dumps(
                    {'held': True, 'released_at': None, 'sim_time': 0.0,
                     'release': 'waiting for the graph: nothing publishes '
                                + ', '.join(missing)})))
            time.sleep(0.01)
        if not self._stop:
            self.get_logger().warn(
                f'real time: no publisher on {", ".join(missing)} after {timeout:g} s; '
                f'starting the clock anyway (the body stays held until they say ready)')

    def _run(self) -> None:
        """The sim thread: the episode's start, the wait for the graph, then the periods."""
        try:
            self._start_episode()
            if self.cfg['lockstep']:
                self._wait_for_graph()
            else:
                self._wait_for_ready_links()
            self._pacer = Pacer(self.cfg['rate_factor'], time.monotonic(), self._now_ns,
                                behind_max=self.cfg['catch_up_limit'])
            self._status_at = (time.monotonic(), self._now_ns)   # (wall, sim ns) of the last
            self._next_status_ns = self._now_ns
            while not self._stop and self._period():
                pass
        except Exception as exc:  # noqa: BLE001 - report and stop the node
            if not self._stop and self.context.ok():
                SimNode.failure = repr(exc)
                self.get_logger().error(f'sim thread failed: {exc!r}')
                self.context.try_shutdown()
        finally:
            self.timing.close()

    def _period(self) -> bool:
        """One sensor period: requests, the sample, then the physics up to the next one
        (lockstep: after the answer). False when the sim is to stop."""
        self._before_period()
        self._now_ns = self.episode.stamp()
        seq0 = self._command_seq
        self._wake.clear()
        self.timing.published(time.monotonic_ns(), self._now_ns)
        self._publish_sample()
        if self._now_ns >= self._next_status_ns:
            wall = time.monotonic()
            wall0, sim0 = self._status_at
            self._publish_status((self._now_ns - sim0) * 1e-9 / max(wall - wall0, 1e-9))
            self._status_at = (wall, self._now_ns)
            self._next_status_ns = self._now_ns + int(self.cfg['status_period'] * 1e9)
        duration = self.cfg['duration']
        if duration > 0.0 and self._now_ns * 1e-9 >= duration - 0.5 * self.plant.dt:
            self.get_logger().info(f'duration {duration:g} s of sim time reached: shutting down')
            self._publish_status(0.0)
            time.sleep(END_LINGER)   # the last /clock and status reach the graph
            self.context.try_shutdown()
            return False
        if not self.cfg['lockstep']:
            self._step_real_time()
            return True
        self._wait_for_answer(seq0)
        if self._stop:
            return False
        if not self._reset_requested.is_set():
            duty = self.episode.command(self._now_ns)
            self.plant.step_sensor_period(duty[0], duty[1])
        return True

    def _step_real_time(self) -> None:
        """One sensor period of physics steps, each with the command of its time, paced: the
        thread sleeps until the period's end on the wall clock and then steps it, each step
        with the commands that had arrived by its time on the pace's clock (queued by
        ``_on_wheel_pwm``), so it wakes once per period, not once per physics step."""
        plant, pacer, n = self.plant, self._pacer, self.plant.steps_per_sample
        pacer.set_factor(self.cfg['rate_factor'], time.monotonic(), self._now_ns)
        wait = pacer.delay(time.monotonic(), self.episode.stamp_after(n))
        if wait > 0.0:
            time.sleep(wait)
        for i in range(n):
            self._now_ns = self.episode.stamp()
            duty = self.episode.command(self._now_ns)
            if i == n - 1:
                plant.mark_imu_velocity()
            plant.step_physics(duty[0], duty[1])
        self._now_ns = self.episode.stamp()
        plant.update_imu_acceleration()

    def destroy_node(self):
        self._stop = True
        self._wake.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self.plant.close()
        return super().destroy_node()


def _failure_status(node, status: int) -> int:
    """1 if the sim thread failed (it shut the node down), else the runner's status."""
    return 1 if status == 0 and SimNode.failure is not None else status


def main(args=None):
    sys.exit(run_node(SimNode, args, finish=_failure_status))


if __name__ == '__main__':
    main()
