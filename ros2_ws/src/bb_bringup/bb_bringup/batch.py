"""The node graph in one process, without DDS: the batch path of sweeps and benchmarks.

:class:`BatchGraph` runs the cores the nodes run -- the PyBullet plant (``sim``), the MPU-6050
model (``imu``), the encoder model (``encoders``), a tilt estimator behind its
:class:`~bb_kalman.estimator.EstimatorRunner` (``tilt_estimator``) and the balance controller
core behind a port of the node's answer rule (``balance_controller``) -- in lockstep, with the
graph's data flow, arithmetic and seeds, so that a run gives the graph's numbers to the bit
(``tests/test_batch_vs_graph.py`` checks it). For each sensor period k:

1. ``sim`` (``sim_node._before_period``): release the body when the
   :class:`~bb_sim.episode.ReleaseGate` says so (``release_time`` after the estimator and the
   controller were both ready, the sample stamps of their ``~/ready``), apply a push that is due; the stamp ``round(step_count * 1e9 / physics_rate)``
   ns; the plant's truth (``/sim/joint_states``, ``/sim/imu``, ``/sim/tilt``);
2. ``encoders``: count edges and estimate speeds (the first sample initialises, dt None);
3. ``imu``: the first sample only starts the clock; later ones give an MPU-6050 reading with
   ``dt`` from the stamps;
4. ``tilt_estimator``: ``runner.process(stamp, gyro, accel)``; from the end of its start-up on,
   an estimate: tilt (sent as a quaternion and read back by the controller with ``asin``,
   :func:`estimate_pitch`) and the bias-corrected rate;
5. ``balance_controller``: :class:`ControllerShell` (the node's rule: each stamp answered at
   most once; ``[0, 0]`` on joint states while no estimate was taken or the newest is older
   than ``input_timeout``; otherwise the core's duty for the estimate and the joint states of
   its stamp). ``/joint_states`` comes first (the shorter path) except for the race at the
   start described at ``BatchConfig.lost_first_estimates``;
6. ``sim``: the answer (the first ``/wheel_pwm`` after the sample) becomes the command; the
   duty applied is the last command, 0 once it is older than ``command_timeout`` (as after a
   lockstep timeout); the plant steps one sensor period.

Not replicated: wall-clock behaviour (the controller's pending timeout, the sim's lockstep
timeout other than through ``first_sample``), the controller's sim-time watchdog (in lockstep
the joint-state rule answers first), parameter changes at run time, ``/sim/reset``.

Nothing here imports rclpy.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from bb_common.quaternion import pitch_from_xyzw, quaternion_from_pitch
from bb_description.robot_params import RobotParams, load_robot_params

from bb_common.joint_states import wheel_means
from bb_control.answering import AnswerRule
from bb_description.urdf import WHEEL_JOINTS
from bb_sim.episode import ReleaseGate
from bb_sim.plant import Plant

ESTIMATORS = ('kalman', 'complementary', 'model')
CONTROLLERS = ('lqr', 'pid')


def sim_stamp_ns(step_count: int, physics_rate: float, offset_ns: int = 0) -> int:
    """The sim node's stamp [ns] after ``step_count`` physics steps (``sim_node.stamp_ns``)."""
    return offset_ns + int(round(step_count * 1.0e9 / physics_rate))


#: What the batch sim waits for (the sim node's default ``ready_topics``, by role).
GATE_PARTIES = ('estimator', 'controller')

@dataclasses.dataclass
class Push:
    """A horizontal impulse [N s] (+x forward) at ``height`` [m] above the axle, at time ``t``."""

    t: float
    impulse: float
    height: float = 0.1


@dataclasses.dataclass
class BatchConfig:
    """One lockstep run of the graph (SI units; defaults = the nodes' defaults).

    ``rig`` = ``(profile, amplitude, period)`` is the sim's rig mode (``mode: rig``): axle in
    the air, tilt driven kinematically from t = 0 like the sim node does; with ``rig_hold`` the
    body is instead held still at 0 until ``release_time`` (so that the estimator's start-up
    sees a still IMU) and the profile starts then (not what the sim node does).
    ``command_timeout`` is the sim's (motors to 0 when the last command is older).
    ``first_sample``: the first sample the other nodes receive (in the graph the samples
    published before DDS matched the subscribers are lost; 0 = all received); per node:
    ``first_imu_sample`` (first ``/sim/imu`` the imu node gets), ``first_estimator_sample``
    (first ``/imu/data_raw`` the estimator takes: not before ``first_imu_sample + 1``),
    ``first_encoder_sample`` (first ``/sim/joint_states`` of the encoders and so of the
    controller); None = from ``first_sample``.
    ``lost_first_estimates``: 1 if the very first estimate reaches the controller after the
    joint states of its sample (which the joint-state rule has then answered [0, 0], "no
    estimate"; the estimate is noted but not used), 0 if it is taken; in the graph this is a
    race between the two paths. Once an estimate is noted the order no longer matters, so
    values above 1 act as 1.
    ``stop_when_fallen`` ends the run at the first sample beyond the controller's fall angle.
    ``imu`` / ``encoder`` / ``estimator_params`` / ``controller_params`` are keyword overrides
    of the cores' configurations.
    """

    duration: float = 5.0
    sensor_rate: float = 200.0
    physics_rate: float = 1000.0
    initial_tilt: float = 0.0
    release_time: float = 0.3
    wait_for_ready: bool = True      # the sim's wait_for_ready: hold until the graph is ready
    seed: int = 0
    imu_seed: int = 0
    estimator: str = 'kalman'
    controller: str = 'lqr'
    dead_zone: float = 0.0
    backlash: float = 0.0
    pwm_bits: int = 0
    rig: tuple | None = None
    pushes: Sequence[Push] = ()
    imu: dict = dataclasses.field(default_factory=dict)
    encoder: dict = dataclasses.field(default_factory=dict)
    estimator_params: dict = dataclasses.field(default_factory=dict)
    controller_params: dict = dataclasses.field(default_factory=dict)
    rig_hold: bool = False
    command_timeout: float = 0.1
    first_sample: int = 0
    first_imu_sample: int | None = None
    first_estimator_sample: int | None = None
    first_encoder_sample: int | None = None
    lost_first_estimates: int = 0
    stop_when_fallen: bool = False

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ValueError(f'estimator must be one of {ESTIMATORS}, got {self.estimator!r}')
        if self.controller not in CONTROLLERS:
            raise ValueError(f'controller must be one of {CONTROLLERS}, got {self.controller!r}')
        if int(self.lost_first_estimates) != self.lost_first_estimates or \
                self.lost_first_estimates < 0:
            raise ValueError(f'lost_first_estimates must be an integer >= 0, got '
                             f'{self.lost_first_estimates!r}')
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f'duration must be > 0 s, got {self.duration!r}')


@dataclasses.dataclass
class Period:
    """What one sensor period ``k`` gave (:meth:`BatchGraph.periods`), before the sim steps.

    ``t_ns`` the sample's stamp; ``sample`` the plant's truth (:class:`bb_sim.plant.Sample`);
    ``joints`` the encoders' ``(position, velocity)`` arrays (rad, rad/s; None before the
    encoders' first sample); ``estimate`` ``(tilt, rate)`` the estimator published for this
    sample (None if none); ``imu`` the MPU-6050 reading (None at the first sample, which
    only starts its clock); ``answer`` the controller's ``(duty, cut)`` (None: no answer).
    """

    k: int
    t_ns: int
    sample: object
    joints: tuple | None
    estimate: tuple | None
    imu: object
    answer: tuple | None


@dataclasses.dataclass
class BatchResult:
    """Per-sample records (arrays of length n_samples) and counters of one run.

    ``t`` [s]; ``tilt`` true tilt [rad]; ``tilt_rate`` [rad/s]; ``x`` axle travel [m];
    ``estimate`` the published ``/tilt`` (NaN where none); ``accel_angle`` atan2(-ax, az) of
    the raw IMU sample (NaN at sample 0, which the IMU does not publish); ``gyro_y`` raw gyro
    rate (NaN at 0); ``duty`` the command applied after sample k; ``answered`` whether the
    controller answered sample k; ``cut`` whether that answer was a motor cut.
    For a replay of an estimator that reads the encoders and the command (the model filter):
    ``encoder_angle`` the mean ``/joint_states`` wheel angle of sample k [rad] (NaN where the
    encoders gave none), ``command`` the ``/wheel_pwm`` duty (mean of both wheels) answering
    sample k (NaN where none).
    """

    t: np.ndarray
    tilt: np.ndarray
    tilt_rate: np.ndarray
    x: np.ndarray
    estimate: np.ndarray
    accel_angle: np.ndarray
    gyro_y: np.ndarray
    duty: np.ndarray
    answered: np.ndarray
    cut: np.ndarray
    gyro_bias_true: np.ndarray
    wheel_angle: np.ndarray
    raw_gyro: np.ndarray
    raw_accel: np.ndarray
    stamp_ns: np.ndarray
    encoder_angle: np.ndarray
    command: np.ndarray
    init_bias: float
    fell: bool
    fall_time: float | None
    released_at: float | None        # episode time of the release (None: never released)
    unanswered: int
    final_state: dict

    @property
    def tilt_messages(self) -> np.ndarray:
        """The ``/tilt`` sequence the estimator published, in order (NaNs left out)."""
        return self.estimate[~np.isnan(self.estimate)]


def make_estimator(cfg: BatchConfig, robot: RobotParams):
    """``(filter, runner)``: the estimator core of ``cfg`` behind its ``EstimatorRunner``."""
    from bb_kalman.complementary import ComplementaryTilt
    from bb_kalman.estimator import EstimatorRunner
    from bb_kalman.model_kalman import ModelKalman
    from bb_kalman.tilt_kalman import TiltKalman
    p = dict(cfg.estimator_params)
    runner_keys = ('accel_range_g', 'gyro_range_dps', 'max_gap')
    runner_kw = {k: p.pop(k) for k in runner_keys if k in p}
    if cfg.estimator == 'kalman':
        f = TiltKalman(**p)
    elif cfg.estimator == 'complementary':
        f = ComplementaryTilt(**p)
    else:
        f = ModelKalman.from_params(robot, **p)
    return f, EstimatorRunner(f, **runner_kw)


def estimate_pitch(theta: float) -> float:
    """The tilt the controller reads from the estimator's ``/imu/data`` orientation.

    The estimator sends ``q = (0, sin(theta/2), 0, cos(theta/2))``; the controller takes the
    pitch ``asin(2 (w y - z x))`` of it, which equals ``theta`` only to rounding: the batch path
    does the same arithmetic so that it stays bit-identical to the graph.
    """
    return pitch_from_xyzw(*quaternion_from_pitch(theta))


class BatchGraph:
    """Build the cores of one run from a :class:`BatchConfig`; :meth:`run` it once."""

    def __init__(self, cfg: BatchConfig | None = None, robot: RobotParams | None = None,
                 plant: Plant | None = None):
        from bb_control.controller import DEFAULT_ARM_DELAY, BalanceController, SafetyLimits
        from bb_imu.encoder import EncoderConfig, EncoderModel
        from bb_imu.mpu6050 import Mpu6050, Mpu6050Config
        self.cfg = cfg = cfg or BatchConfig()
        self.robot = robot = robot or load_robot_params()
        if plant is None:
            plant = Plant(robot, physics_rate=cfg.physics_rate, sensor_rate=cfg.sensor_rate,
                          dead_zone=cfg.dead_zone, backlash=cfg.backlash, pwm_bits=cfg.pwm_bits,
                          seed=cfg.seed)
            self._own_plant = True
        else:
            plant.configure_motors(dead_zone=cfg.dead_zone, backlash=cfg.backlash,
                                   pwm_bits=cfg.pwm_bits)
            self._own_plant = False
        self.plant = plant
        self.imu = Mpu6050(Mpu6050Config(seed=cfg.imu_seed, **cfg.imu))
        self.encoders = EncoderModel(EncoderConfig(**cfg.encoder))
        self.filter, self.runner = make_estimator(cfg, robot)
        self._feeds = hasattr(self.filter, 'set_wheel_angle')   # /joint_states, /wheel_pwm
        from bb_kalman.model_kalman import mean_wheel_angle
        self._mean_wheel_angle = mean_wheel_angle
        cp = {'arm_delay': DEFAULT_ARM_DELAY, **cfg.controller_params}   # the node's default
        limits = SafetyLimits(**{k: cp.pop(k) for k in ('fall_angle', 'rearm_angle',
                                                         'input_timeout', 'arm_time', 'arm_delay')
                                 if k in cp})
        self.controller = BalanceController(robot, mode=cfg.controller, limits=limits, **cp)
        self.rule = AnswerRule(self.controller)     # the node's answering rule

    def detach_controller(self) -> None:
        """Stop the balance controller (another publisher of ``/wheel_pwm`` takes over).

        From the next period on the controller answers nothing: every period must then get
        its duty by ``send`` (:meth:`periods`), or the sim's ``command_timeout`` cuts the
        motors, as in the graph without a controller node.
        """
        self.rule = None

    def close(self) -> None:
        if self._own_plant:
            self.plant.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _start_episode(self) -> bool:
        """The sim node's episode start; returns True if a held rig is still to be started."""
        cfg, plant = self.cfg, self.plant
        if cfg.rig is not None:
            plant.reset(0.0)
            if cfg.rig_hold and cfg.release_time > 0.0:
                plant.hold(True)
                return True
            plant.set_rig(*cfg.rig)
            return False
        plant.reset(cfg.initial_tilt)
        plant.hold(self.gate.holds)
        return False

    def _controller_answer(self, t_ns: int, joints, estimate, skipped: bool):
        """``balance_controller`` on sample ``t_ns``: ``(duty, cut)`` of the first
        ``/wheel_pwm`` it publishes after the sample (what the sim takes), or None.

        The lockstep graph's order: ``/joint_states`` (the shorter path), then the estimator's
        ``/imu/data`` or its word that it skipped the sample. The estimator reports skips, so
        before its first estimate a joint state waits for it -- except in the start-up race
        ``BatchConfig.lost_first_estimates``, where the joint state was answered [0, 0] at once.
        When nothing came, the sim waits, and the controller's wall timeouts fire first.
        """
        rule = self.rule
        if rule is None:
            return None
        lost = (estimate is not None and rule.newest_est_ns is None
                and self._lost < self.cfg.lost_first_estimates)
        self._lost += lost
        answers = []
        if joints is not None:
            phi, phi_dot = wheel_means(WHEEL_JOINTS, joints[0], joints[1])
            answers += rule.on_joint_states(t_ns, phi, phi_dot, reports_skips=not lost)
        if estimate is not None:
            answers += rule.on_estimate(t_ns, estimate_pitch(estimate[0]), float(estimate[1]))
        elif skipped:
            answers += rule.on_skipped(t_ns)
        if not answers:
            answers = rule.on_wall_time(math.inf)
        return (answers[0].duty, answers[0].cut) if answers else None

    def run(self) -> BatchResult:
        """Run the episode with the controller's answers (the lockstep graph's run)."""
        for _ in self.periods():
            pass
        return self.result

    def periods(self):
        """The episode one sensor period at a time: a generator of :class:`Period`.

        Each period is yielded after the controller's answer and before the sim takes it;
        ``send(duty)`` replaces the answer by ``duty`` (a ``/wheel_pwm`` of another publisher,
        both wheels), ``next()`` or ``send(None)`` keeps it. When the generator ends (the
        duration, or a fall with ``stop_when_fallen``) :attr:`result` holds the
        :class:`BatchResult`; :meth:`run` is this loop with no duty sent.
        """
        cfg, plant = self.cfg, self.plant
        n = int(round(cfg.duration * cfg.sensor_rate))
        gate = self.gate = ReleaseGate(
            cfg.release_time, GATE_PARTIES if cfg.wait_for_ready and cfg.rig is None else ())
        rig_pending = self._start_episode()
        pushes = sorted(cfg.pushes, key=lambda p: p.t)
        push_i = 0
        rec = {k: np.full(n, np.nan) for k in ('t', 'tilt', 'tilt_rate', 'x', 'estimate',
                                               'accel_angle', 'gyro_y', 'duty', 'bias',
                                               'encoder_angle', 'command')}
        wheels = np.full((n, 2), np.nan)
        raw_g = np.full((n, 3), np.nan)
        raw_a = np.full((n, 3), np.nan)
        stamps = np.zeros(n, dtype=np.int64)
        answered = np.zeros(n, dtype=bool)
        cut = np.zeros(n, dtype=bool)
        imu_last_ns = None
        enc_last_ns = None
        command = 0.0                 # the sim's last valid command (both wheels)
        last_command_ns = None
        unanswered = 0
        fell, fall_time = False, None
        fall_angle = self.controller.limits.fall_angle
        init_bias = math.nan
        last_k = n - 1
        half_dt = 0.5 * plant.dt
        self._lost = 0
        first_imu = cfg.first_sample if cfg.first_imu_sample is None else cfg.first_imu_sample
        first_est = first_imu + 1 if cfg.first_estimator_sample is None \
            else cfg.first_estimator_sample
        first_enc = cfg.first_sample if cfg.first_encoder_sample is None \
            else cfg.first_encoder_sample
        for k in range(n):
            # sim, _before_period(): release (and a held rig's start), scheduled pushes
            if rig_pending and plant.t >= cfg.release_time - half_dt:
                plant.hold(False)
                plant.set_rig(*cfg.rig)
                rig_pending = False
            elif plant.held and gate.due(plant.t, half_dt):
                plant.hold(False)
                gate.mark_released(plant.t)
            while push_i < len(pushes) and plant.t >= pushes[push_i].t - half_dt:
                if pushes[push_i].impulse != 0.0:
                    plant.push(pushes[push_i].impulse, pushes[push_i].height)
                push_i += 1
            t_ns = sim_stamp_ns(plant.step_count, plant.physics_rate)
            s = plant.sample()
            rec['t'][k] = s.t
            stamps[k] = t_ns
            rec['tilt'][k] = s.tilt
            rec['tilt_rate'][k] = s.tilt_rate
            rec['x'][k] = s.x
            wheels[k] = s.wheel_angle
            answer = None
            estimate = None
            smp = None
            skipped = False      # the estimator took the sample and gave no estimate
            joints = None
            if k >= first_enc:
                # encoders (/sim/joint_states -> /joint_states)
                dt_enc = None if enc_last_ns is None else (t_ns - enc_last_ns) * 1e-9
                enc_last_ns = t_ns
                joints = self.encoders.update(s.wheel_angle, dt_enc)
                rec['encoder_angle'][k] = self._mean_wheel_angle(joints[0])
            if k >= first_imu:
                # imu (/sim/imu -> /imu/data_raw) -> estimator (/imu/data, /tilt)
                if imu_last_ns is None:
                    imu_last_ns = t_ns            # the first sample only starts the clock
                else:
                    dt = (t_ns - imu_last_ns) * 1e-9
                    imu_last_ns = t_ns
                    smp = self.imu.sample(s.imu_specific_force, s.imu_angular_velocity, dt)
                    g = smp.angular_velocity
                    acc = smp.linear_acceleration
                    gyro = (float(g[0]), float(g[1]), float(g[2]))
                    accel = (float(acc[0]), float(acc[1]), float(acc[2]))
                    rec['accel_angle'][k] = math.atan2(-accel[0], accel[2])
                    rec['gyro_y'][k] = gyro[1]
                    rec['bias'][k] = float(self.imu.gyro_bias[1])
                    raw_g[k] = gyro
                    raw_a[k] = accel
                    if k >= first_est:
                        if self._feeds and joints is not None:
                            self.filter.set_wheel_angle(self._mean_wheel_angle(joints[0]))
                        if self.runner.process(t_ns, gyro, accel):
                            theta = self.filter.angle
                            if math.isnan(init_bias) and self.filter.stats is not None:
                                init_bias = self.filter.stats.bias
                            rec['estimate'][k] = theta
                            estimate = (theta, self.runner.rate_y)
                            gate.update('estimator', True, s.t)
                        else:
                            skipped = True
                            if not self.filter.initialised:
                                gate.update('estimator', False, s.t)
            answer = self._controller_answer(t_ns, joints, estimate, skipped)
            duty_sent = yield Period(k, t_ns, s, joints, estimate, smp, answer)
            if duty_sent is not None:
                answer = (float(duty_sent), False)
            # sim: the first /wheel_pwm after the sample (or a lockstep timeout), then
            # _command(): the last valid command, zero once older than command_timeout
            if answer is None:
                unanswered += 1
            else:
                gate.update('controller', self.controller.ready, s.t)
                command = answer[0]
                rec['command'][k] = command
                last_command_ns = t_ns
                if self._feeds and k >= first_est:
                    self.filter.set_command(command)
                answered[k] = True
                cut[k] = answer[1]
            if last_command_ns is None or (t_ns - last_command_ns) * 1e-9 > cfg.command_timeout:
                duty = 0.0
            else:
                duty = command
            rec['duty'][k] = duty
            if not fell and cfg.rig is None and abs(s.tilt) > fall_angle:
                fell, fall_time = True, s.t
                if cfg.stop_when_fallen:
                    last_k = k
                    break
            plant.step_sensor_period(duty, duty)
        m = last_k + 1
        s = plant.sample()
        final = dict(t=s.t, tilt=s.tilt, tilt_rate=s.tilt_rate, x=s.x, x_dot=s.x_dot,
                     wheel_angle=tuple(s.wheel_angle), wheel_speed=tuple(s.wheel_speed))
        self.result = BatchResult(
            t=rec['t'][:m], tilt=rec['tilt'][:m], tilt_rate=rec['tilt_rate'][:m],
            x=rec['x'][:m], estimate=rec['estimate'][:m], accel_angle=rec['accel_angle'][:m],
            gyro_y=rec['gyro_y'][:m], duty=rec['duty'][:m], answered=answered[:m],
            cut=cut[:m], gyro_bias_true=rec['bias'][:m], wheel_angle=wheels[:m],
            raw_gyro=raw_g[:m],
            raw_accel=raw_a[:m], stamp_ns=stamps[:m], encoder_angle=rec['encoder_angle'][:m],
            command=rec['command'][:m], init_bias=init_bias, fell=fell,
            fall_time=fall_time, released_at=gate.released_at, unanswered=unanswered,
            final_state=final)


def run(cfg: BatchConfig | None = None, robot: RobotParams | None = None,
        plant: Plant | None = None) -> BatchResult:
    """Run one lockstep scenario in this process (see the module docstring)."""
    with BatchGraph(cfg, robot, plant) as graph:
        return graph.run()
