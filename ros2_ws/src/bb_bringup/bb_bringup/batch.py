"""The node graph in one process, without DDS: the batch path of sweeps and benchmarks.

:class:`BatchGraph` runs the cores the nodes run -- the PyBullet plant behind the sim's
:class:`~bb_sim.episode.Episode` (``sim``), the MPU-6050 model (``imu``), the encoder model
(``encoders``), a tilt estimator behind its :class:`~bb_kalman.estimator.EstimatorRunner`
(``tilt_estimator``) and the balance controller core behind the node's
:class:`~bb_control.answering.AnswerRule` (``balance_controller``) -- in lockstep, with the
graph's data flow, arithmetic and seeds, so that a run gives the graph's numbers to the bit
(``tests/test_batch_vs_graph.py`` checks it). For each sensor period k:

1. ``sim`` (as ``sim_node``): ``Episode.before_period`` (the release when the
   :class:`~bb_sim.episode.ReleaseGate` says so, pushes due), the stamp ``Episode.stamp``,
   the plant's truth (``/sim/joint_states``, ``/sim/imu``, ``/sim/tilt``), ``Episode.observe``
   (falls);
2. ``encoders``: count edges and estimate speeds (the first sample initialises, dt None);
3. ``imu``: the first sample only starts the clock; later ones give an MPU-6050 reading with
   ``dt`` from the stamps;
4. ``tilt_estimator``: ``runner.process(stamp, gyro, accel)``; for every sample with a usable
   stamp an ``/imu/data``: from the end of its start-up on an estimate (tilt sent as a
   quaternion and read back by the controller with ``asin``, :func:`estimate_pitch`, and the
   bias-corrected rate), else "no estimate";
5. ``balance_controller``: the ``AnswerRule`` given the sample's messages in the lockstep
   graph's order (``/joint_states`` first, the shorter path; the race at the start is
   ``BatchConfig.lost_first_estimates``); when nothing answers, its wall timeouts fire (the
   lockstep sim waits longer than they);
6. ``sim``: the answer (the first ``/wheel_pwm`` after the sample) becomes the command
   (``Episode.take_command``); the duty applied is ``Episode.command`` (0 once the last
   command is older than ``command_timeout``); the plant steps one sensor period.

Not replicated: the sim's lockstep timeout other than through ``first_sample``, the
controller's sim-time watchdog (in lockstep the joint-state rule answers first), parameter
changes at run time, ``/sim/reset``.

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
from bb_sim.episode import Episode, EpisodeSettings, Push, ReleaseGate  # noqa: F401 (Push)
from bb_sim.plant import Plant

ESTIMATORS = ('kalman', 'complementary', 'model')
CONTROLLERS = ('lqr', 'pid')


#: What the batch sim waits for (the sim node's default ``ready_topics``, by role).
GATE_PARTIES = ('estimator', 'controller')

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
    ``lost_first_estimates``: 1 if the controller heard nothing from the estimator before its
    very first estimate (its ``/imu/data`` link matched late, the start-up's "no estimate"
    messages lost), so that the joint states of that sample were answered [0, 0] at once
    ("no estimate"; the estimate is noted but not used), 0 if it is taken; in the graph this is
    a race at the start. Once an estimate is noted the estimator is heard, so values above 1
    act as 1.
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

    def first_samples(self) -> tuple[int, int, int]:
        """The first sample of the imu node, of the estimator and of the encoders."""
        imu = self.first_sample if self.first_imu_sample is None else self.first_imu_sample
        est = imu + 1 if self.first_estimator_sample is None else self.first_estimator_sample
        enc = self.first_sample if self.first_encoder_sample is None \
            else self.first_encoder_sample
        return imu, est, enc


@dataclasses.dataclass(slots=True)
class Period:
    """What one sensor period ``k`` gave (:meth:`BatchGraph.periods`), before the sim steps.

    ``t_ns`` the sample's stamp; ``sample`` the plant's truth (:class:`bb_sim.plant.Sample`);
    ``joints`` the encoders' ``(position, velocity)``, one float per wheel each (rad, rad/s;
    None before the encoders' first sample); ``estimate`` ``(tilt, rate)`` the estimator
    published for this sample (None if none); ``imu`` the MPU-6050 reading (None at the first
    sample, which only starts its clock); ``answer`` the controller's ``(duty, cut)`` (None:
    no answer).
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
    from bb_kalman.tuning import tuning_problem
    p = dict(cfg.estimator_params)
    runner_keys = ('accel_range_g', 'gyro_range_dps', 'max_gap')
    runner_kw = {k: p.pop(k) for k in runner_keys if k in p}
    problem = None if p.pop('allow_unsafe_tuning', False) else tuning_problem(cfg.estimator, p)
    if problem:   # the estimator node's rule (bb_kalman.tuning)
        raise ValueError(f'estimator_params: {problem}; set allow_unsafe_tuning to run it anyway')
    if cfg.estimator == 'kalman':
        f = TiltKalman(**p)
    elif cfg.estimator == 'complementary':
        f = ComplementaryTilt(**p)
    else:
        f = ModelKalman.from_params(robot, **p)
    return f, EstimatorRunner(f, **runner_kw)


def one_blas_thread():
    """A context in which scipy's and numpy's BLAS run on one thread (``threadpoolctl``).

    A batch run's cores are designed at construction (LQR and observer Riccati solutions, the
    model's discretisation: scipy's LAPACK on OpenBLAS). After such a call OpenBLAS's worker
    thread busy-waits for about 0.1 s of CPU on the other core, i.e. during the run that
    follows (docs/benchmarks.md, "The batch path's speed"). The designs on one
    thread give the same numbers (the matrices are far below OpenBLAS's threading sizes) and
    leave no thread spinning.
    """
    from threadpoolctl import threadpool_limits
    return threadpool_limits(1, user_api='blas')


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
        with one_blas_thread():     # the cores' designs (Riccati solutions, discretisations)
            self.imu = Mpu6050(Mpu6050Config(seed=cfg.imu_seed, **cfg.imu))
            self.encoders = EncoderModel(EncoderConfig(**cfg.encoder))
            self.filter, self.runner = make_estimator(cfg, robot)
            cp = {'arm_delay': DEFAULT_ARM_DELAY, **cfg.controller_params}   # the node's default
            limits = SafetyLimits(**{k: cp.pop(k) for k in (
                'fall_angle', 'rearm_angle', 'input_timeout', 'arm_time', 'arm_delay') if k in cp})
            self.controller = BalanceController(robot, mode=cfg.controller, limits=limits, **cp)
        self._feeds = hasattr(self.filter, 'set_wheel_angle')   # /joint_states, /wheel_pwm
        self.rule = AnswerRule(self.controller)     # the node's answering rule

    def detach_controller(self) -> None:
        """Stop the balance controller (another publisher of ``/wheel_pwm`` takes over).

        From the next period on the controller answers nothing: every period must then get
        its duty by ``send`` (:meth:`periods`), or the sim's ``command_timeout`` cuts the
        motors, as in the graph without a controller node.
        """
        self.rule = None

    def sim_time(self) -> float:
        """Sim time [s] of the period being stepped (the sample's stamp): what a node's clock
        reads while it answers that sample in lockstep (``bb_bringup.delayed`` adds a lag)."""
        return self.episode.stamp() * 1e-9

    def close(self) -> None:
        if self._own_plant:
            self.plant.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _controller_answer(self, t_ns: int, joints, estimate, heard: bool):
        """``balance_controller`` on sample ``t_ns``: ``(duty, cut)`` of the first
        ``/wheel_pwm`` it publishes after the sample (what the sim takes), or None.

        The lockstep graph's order: ``/joint_states`` (the shorter path), then the estimator's
        ``/imu/data`` (``heard``: it published one; ``estimate`` None: "no estimate"). The
        estimator is connected, so a joint state waits for its message; in the start-up race
        ``BatchConfig.lost_first_estimates`` the controller's link is matched only at the first
        estimate (none of the "no estimate" messages heard, joint states answered at once).
        When nothing answered, the sim waits, and the controller's wall timeouts fire first.
        """
        rule = self.rule
        if rule is None:
            return None
        unheard = (heard and rule.newest_est_ns is None
                   and self._lost < self.cfg.lost_first_estimates)
        if unheard and estimate is not None:
            self._lost += 1              # heard, after its joint state was answered at once
        first = None                     # the first answer published after the sample
        if joints is not None:
            phi, phi_dot = wheel_means(WHEEL_JOINTS, joints[0], joints[1])
            answers = rule.on_joint_states(t_ns, phi, phi_dot, estimator_connected=not unheard)
            if answers:
                first = answers[0]
        if heard and not (unheard and estimate is None):
            answers = rule.on_estimate(t_ns, None if estimate is None else
                                       (estimate_pitch(estimate[0]), float(estimate[1])))
            if answers and first is None:
                first = answers[0]
        if first is None:
            answers = rule.on_wall_time(math.inf)
            if answers:
                first = answers[0]
        return None if first is None else (first.duty, first.cut)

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
        self.gate = ReleaseGate(
            cfg.release_time, GATE_PARTIES if cfg.wait_for_ready and cfg.rig is None else ())
        episode = self.episode = Episode(plant, self.gate, EpisodeSettings(
            initial_tilt=cfg.initial_tilt, release_time=cfg.release_time, rig=cfg.rig,
            rig_hold=cfg.rig_hold, pushes=cfg.pushes, command_timeout=cfg.command_timeout,
            fall_angle=self.controller.limits.fall_angle))
        episode.start()
        rec = _Records(n)
        self._imu_last_ns = self._enc_last_ns = None
        self._lost = 0
        self._init_bias = math.nan
        self._first = self.cfg.first_samples()    # (imu, estimator, encoders)
        first_est = self._first[1]
        m = n
        # the per-period calls, looked up once
        before_period, stamp, observe = episode.before_period, episode.stamp, episode.observe
        take_command, command = episode.take_command, episode.command
        sample, step = plant.sample, plant.step_sensor_period
        sense, controller_answer = self._sense, self._controller_answer
        gate_update, controller = self.gate.update, self.controller
        duties, stop_when_fallen = rec.duty, cfg.stop_when_fallen
        for k in range(n):
            # sim: release, pushes, the sample (its truth on /sim/*)
            before_period()
            t_ns = stamp()
            s = sample()
            observe(s.tilt)
            rec.sample(k, t_ns, s)
            joints, smp, estimate, heard = sense(k, t_ns, s, rec)
            answer = controller_answer(t_ns, joints, estimate, heard)
            duty_sent = yield Period(k, t_ns, s, joints, estimate, smp, answer)
            if duty_sent is not None:
                answer = (float(duty_sent), False)
            # sim: the first /wheel_pwm after the sample (or a lockstep timeout), then the
            # last valid command, zero once older than command_timeout
            if answer is None:
                rec.unanswered += 1
            else:
                gate_update('controller', controller.ready, s.t)
                take_command((answer[0], answer[0]), t_ns)
                if self._feeds and k >= first_est:
                    self.filter.set_command(answer[0])
                rec.answer(k, answer)
            duty = command(t_ns)[0]
            duties[k] = duty
            if stop_when_fallen and episode.fell_at is not None:
                m = k + 1
                break
            step(duty, duty)
        self.result = rec.result(m, plant.sample(), self._init_bias, episode.fell_at,
                                 self.gate.released_at)

    def _sense(self, k: int, t_ns: int, s, rec: '_Records'):
        """``encoders``, ``imu`` and ``tilt_estimator`` on sample k: ``(joints, imu sample,
        estimate, heard)`` (None where the node published nothing; ``heard``: the estimator
        published an ``/imu/data`` of the sample, with ``estimate`` or "no estimate")."""
        first_imu, first_est, first_enc = self._first
        joints = None
        if k >= first_enc:
            # encoders (/sim/joint_states -> /joint_states); the first sample initialises
            dt = None if self._enc_last_ns is None else (t_ns - self._enc_last_ns) * 1e-9
            self._enc_last_ns = t_ns
            joints = self.encoders.read(s.wheel_angle, dt)
            rec.encoder_angle[k] = wheel_means(WHEEL_JOINTS, joints[0])[0]
        if k < first_imu:
            return joints, None, None, False
        # imu (/sim/imu -> /imu/data_raw): the first sample only starts its clock
        if self._imu_last_ns is None:
            self._imu_last_ns = t_ns
            return joints, None, None, False
        dt = (t_ns - self._imu_last_ns) * 1e-9
        self._imu_last_ns = t_ns
        smp = self.imu.sample(s.imu_specific_force, s.imu_angular_velocity, dt)
        gyro, accel = smp.gyro, smp.accel                  # 3 floats each
        rec.raw(k, gyro, accel, self.imu.gyro_bias_y)
        if k < first_est:
            return joints, smp, None, False
        # tilt_estimator (/imu/data_raw -> /imu/data, /tilt)
        if self._feeds and joints is not None:
            self.filter.set_wheel_angle(wheel_means(WHEEL_JOINTS, joints[0])[0])
        if not self.runner.process(t_ns, gyro, accel):
            if not self.filter.initialised:
                self.gate.update('estimator', False, s.t)
            return joints, smp, None, self.runner.stamp_usable
        theta = self.filter.angle
        if math.isnan(self._init_bias) and self.filter.stats is not None:
            self._init_bias = self.filter.stats.bias
        rec.estimate[k] = theta
        self.gate.update('estimator', True, s.t)
        return joints, smp, (theta, self.runner.rate_y), True


class _Records:
    """The per-sample records of one batch run (:class:`BatchResult`'s arrays).

    Kept as Python lists while the run goes (a list item is set in a fraction of the time of
    a numpy element) and made into the arrays by :meth:`result`.
    """

    FLOATS = ('t', 'tilt', 'tilt_rate', 'x', 'estimate', 'accel_angle', 'gyro_y', 'duty',
              'bias', 'encoder_angle', 'command')

    def __init__(self, n: int):
        nan = math.nan
        for name in self.FLOATS:
            setattr(self, name, [nan] * n)
        self.wheels = [(nan, nan)] * n
        self.raw_gyro = [(nan, nan, nan)] * n
        self.raw_accel = [(nan, nan, nan)] * n
        self.stamps = [0] * n
        self.answered = [False] * n
        self.cut = [False] * n
        self.unanswered = 0

    def sample(self, k: int, t_ns: int, s) -> None:
        self.t[k], self.stamps[k], self.tilt[k] = s.t, t_ns, s.tilt
        self.tilt_rate[k], self.x[k], self.wheels[k] = s.tilt_rate, s.x, s.wheel_angle

    def raw(self, k: int, gyro, accel, bias: float) -> None:
        self.accel_angle[k] = math.atan2(-accel[0], accel[2])
        self.gyro_y[k], self.bias[k] = gyro[1], bias
        self.raw_gyro[k], self.raw_accel[k] = gyro, accel

    def answer(self, k: int, answer) -> None:
        self.command[k], self.cut[k] = answer
        self.answered[k] = True

    def result(self, m: int, s, init_bias: float, fall_time, released_at) -> BatchResult:
        """The first ``m`` samples as a :class:`BatchResult`; ``s`` the plant's final sample."""
        final = dict(t=s.t, tilt=s.tilt, tilt_rate=s.tilt_rate, x=s.x, x_dot=s.x_dot,
                     wheel_angle=tuple(s.wheel_angle), wheel_speed=tuple(s.wheel_speed))

        def floats(values):
            return np.array(values[:m], dtype=float)

        def rows(values, width):
            return np.array(values[:m], dtype=float).reshape(m, width)

        return BatchResult(
            t=floats(self.t), tilt=floats(self.tilt), tilt_rate=floats(self.tilt_rate),
            x=floats(self.x), estimate=floats(self.estimate),
            accel_angle=floats(self.accel_angle), gyro_y=floats(self.gyro_y),
            duty=floats(self.duty), answered=np.array(self.answered[:m], dtype=bool),
            cut=np.array(self.cut[:m], dtype=bool), gyro_bias_true=floats(self.bias),
            wheel_angle=rows(self.wheels, 2), raw_gyro=rows(self.raw_gyro, 3),
            raw_accel=rows(self.raw_accel, 3),
            stamp_ns=np.array(self.stamps[:m], dtype=np.int64),
            encoder_angle=floats(self.encoder_angle), command=floats(self.command),
            init_bias=init_bias, fell=fall_time is not None, fall_time=fall_time,
            released_at=released_at, unanswered=self.unanswered, final_state=final)


def run(cfg: BatchConfig | None = None, robot: RobotParams | None = None,
        plant: Plant | None = None) -> BatchResult:
    """Run one lockstep scenario in this process (see the module docstring)."""
    with BatchGraph(cfg, robot, plant) as graph:
        return graph.run()
