"""A full-state Kalman filter on the robot's linear model: what the accelerometer really measures.

Pure numpy/scipy (no rclpy). The report's filters take ``atan2(-ax, az)`` for the tilt, which is
right only when gravity is the only specific force. On a balancing robot the IMU, at height
``h`` above the axle, measures (body frame, exact for the planar rigid body)::

    f_x = a cos(theta) + h theta_dd - g sin(theta)
    f_z = a sin(theta) + g cos(theta) - h theta_d^2           (a = x_dd, the axle's acceleration)

This filter estimates the whole state of the derived model (``bb_description.linear_model``,
docs/model.md) plus the gyro bias, and predicts ``f_x, f_z`` from it and the command:

    s = [x, x_dot, theta, theta_dot, b, e]                    (m, m/s, rad, rad/s, rad/s, rad)
    s_dot = A s + B V + w                                     (A, B: the linear model; b constant)
    gyro     y_g = theta_dot + b + n_g                        (rad/s)
    encoder  x / r - theta = the edge a count change crossed   (rad, mean of both wheels)
    accel    y_a = [f_x, f_z](s, V) + n_a                     (m/s^2, linearised at the prediction)

with ``x_dd, theta_dd`` in ``f`` the rows of ``A s + B V``. ``V`` is the voltage applied over the
last sample interval: the last command (duty in [-1, 1], mean of both wheels) through the robot's
drive train (``bb_description.drive_train.motor_voltage``: clipped, 0 in the motor's dead zone,
times the supply voltage), 0 when the command is older than ``command_timeout`` (the sim's and a
motor driver's rule). With gear backlash (``gear_backlash`` > 0) the motors drive the wheels only
while the gears are engaged (:class:`DrivePlay`): over a step engaged for the fraction ``f`` the
model is ``A0 + f (A - A0)``, ``f B``, with ``A0`` the robot without its motors.

Noise from stated figures (:class:`ModelKalmanNoise`): the gyro and accelerometer white noise
densities of the MPU-6050 datasheet (per-sample variance ``rho^2 fs / 2`` plus the LSB's
``q^2 / 12``), the report's bias random walk (``Q_gyro``), the encoder's tick, and the model's
uncertainty as a voltage error ``voltage_sigma`` (8-bit PWM) and a disturbance force density on
the body (the model's one-step error measured against the simulated plant).

The encoder is read by its edges (:class:`EdgeTracker`): a count change locates the edge it
crossed exactly, the report's decoder's miscounts (at reversals within a tick) are tracked, and
between changes the angle is bounded by the neighbouring edges. ``encoder_model='reading'``
keeps the earlier model: every reading, with ``y_e = x / r - theta - e`` and the reading's
error ``e`` a state that decorrelates with travel (:meth:`ModelKalman._step_matrices`); with
edges ``e`` is not measured. From the stationary start-up until the gyro or the encoder first show motion
the body is *held* (a hand, the sim's hold): travel and tilt stay, speeds are zero, the command
moves nothing, the accelerometer measures gravity alone (:attr:`ModelKalman.held`).
:attr:`ModelKalman.record` and :func:`rts_smooth` give the fixed-interval smoother over the
filter's steps (the bound of docs/estimation.md).

Robustness (the release, pushes, impacts): every measurement's normalised innovation
``nu' S^-1 nu`` is checked against a chi-square gate. An accelerometer sample beyond it is not
used (counted; the encoder, whose error is bounded by a tick, is not gated); a gyro sample beyond it is a push or an impact: the rate and the
speed get the covariance of an unknown impulse of the size of the innovation before the update,
so the state takes the jump and the bias (whose covariance is unchanged) does not. After
``max_rejections`` rejected samples in a row of one kind the next one is used anyway (the
filter, not the sensor, is then likely wrong).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg

from bb_description.drive_train import DriveTrain
from bb_description.linear_model import _motor_coefficients, linearized_model
from bb_kalman.estimator import (
    DEFAULT_INIT_MAX_RATE_STD, DEFAULT_INIT_SAMPLES, StationaryStats, TiltEstimator, _positive)

DEG = math.pi / 180.0
STANDARD_GRAVITY = 9.80665

# -- stated figures -----------------------------------------------------------------------------
DATASHEET_ACCEL_NOISE_DENSITY = 400e-6 * STANDARD_GRAVITY
"""MPU-6050 datasheet: 400 ug/sqrt(Hz) [m/s^2/sqrt(Hz)]."""
DATASHEET_GYRO_NOISE_DENSITY = 0.005 * DEG
"""MPU-6050 datasheet: 0.005 deg/s/sqrt(Hz) [rad/s/sqrt(Hz)]."""
REPORT_BIAS_WALK = math.sqrt(0.01) * DEG
"""rad/s/sqrt(s): the random walk the report's Q_gyro = 0.01 (deg/s)^2/s stands for."""
ENCODER_COUNTS_PER_REV = 562
"""The report's encoders: 562 counts per wheel revolution (rising edges of A, 47:1 gearbox)."""
PWM_VOLTAGE_SIGMA = 12.0 / 255.0 / math.sqrt(12.0)
"""V: the command's quantisation on the report's drive (8-bit PWM, 255 steps of 12 V):
one step / sqrt(12) = 0.0136 V, the voltage error the model's input carries."""
DISTURBANCE_FORCE_DENSITY = 0.003
"""N/sqrt(Hz): white horizontal force on the body's centre of mass standing for everything the
model leaves out. Measured (docs/estimation.md): the model's one-step prediction error against the
simulated plant (LQR from 0.15 rad, 5 ms steps) is 3.9e-4 rad/s rms in the tilt rate and
4.8e-5 m/s in the speed, i.e. 0.0028 and 0.0009 N/sqrt(Hz) through the model's force map."""
ACCEL_LSB = STANDARD_GRAVITY / 16384.0       # +-2 g
GYRO_LSB = DEG / 32.8                        # +-1000 deg/s
DEFAULT_GATE = 16.0
"""Chi-square gate on the normalised innovation per measured component (1 dof: 16 is p = 6e-5,
4 sigma); the 2-dof accelerometer gate is twice this (p = 1e-7)."""
DEFAULT_MAX_REJECTIONS = 40
"""Consecutive rejected samples of one kind (0.2 s at 200 Hz) after which the next is used."""
DEFAULT_COMMAND_TIMEOUT = 0.1
"""s: a command older than this is taken as 0 V (the sim's ``command_timeout``)."""
DV2_WEIGHT = 0.05
"""Weight of each new command in the running mean square of the change between commands."""
LIVE_COMMAND_DELAY = 0.005
"""s: the longest a command takes from its IMU sample to the motors live (the estimator, the
controller, the messages: one 200 Hz period, beyond which the sim counts an answer late); the
node's default. The core's default is 0: each command acts from its sample, as in lockstep and
on the batch path, where the sim waits for the answer."""


@dataclasses.dataclass(frozen=True)
class ModelKalmanNoise:
    """The stated figures the filter's covariances follow from (SI units).

    Attributes
    ----------
    accel_noise_density : float
        Accelerometer white noise per axis [m/s^2/sqrt(Hz)].
    gyro_noise_density : float
        Gyro white noise [rad/s/sqrt(Hz)].
    bias_walk : float
        Gyro bias random walk [rad/s/sqrt(s)].
    encoder_counts_per_rev : int
        Encoder counts per wheel revolution; the angle's variance is ``tick^2 / 12`` per wheel.
    voltage_sigma : float
        Standard deviation of the voltage the motors really get against the model's [V].
    force_density : float
        White disturbance force on the body's centre of mass [N/sqrt(Hz)].
    accel_lsb, gyro_lsb : float
        One LSB of the configured range (quantisation ``lsb^2 / 12``).
    """

    accel_noise_density: float = DATASHEET_ACCEL_NOISE_DENSITY
    gyro_noise_density: float = DATASHEET_GYRO_NOISE_DENSITY
    bias_walk: float = REPORT_BIAS_WALK
    encoder_counts_per_rev: int = ENCODER_COUNTS_PER_REV
    voltage_sigma: float = PWM_VOLTAGE_SIGMA
    force_density: float = DISTURBANCE_FORCE_DENSITY
    accel_lsb: float = ACCEL_LSB
    gyro_lsb: float = GYRO_LSB

    def __post_init__(self):
        for f in dataclasses.fields(self):
            _positive(f.name, getattr(self, f.name))

    @property
    def encoder_tick(self) -> float:
        """rad per count."""
        return 2.0 * math.pi / self.encoder_counts_per_rev

    def gyro_variance(self, dt: float) -> float:
        """Per-sample gyro variance [(rad/s)^2]: ``rho^2 / (2 dt) + lsb^2 / 12``."""
        return self.gyro_noise_density ** 2 * 0.5 / dt + self.gyro_lsb ** 2 / 12.0

    def accel_variance(self, dt: float) -> float:
        """Per-sample accelerometer variance per axis [(m/s^2)^2]."""
        return self.accel_noise_density ** 2 * 0.5 / dt + self.accel_lsb ** 2 / 12.0

    def encoder_variance(self) -> float:
        """Variance of the counted wheel angle [rad^2]: ``tick^2 / 12 + (tick / 4)^2``.

        A tick's quantisation, plus the counter's hysteresis: the report's decoding counts the
        rising edge of A going forward and the other edge, half a tick away, going back, so the
        reading's mean moves by +-tick/4 with the direction. Both wheels turn alike while
        balancing, so their mean is no better than one wheel.
        """
        tick = self.encoder_tick
        return tick * tick / 12.0 + (0.25 * tick) ** 2


def mean_duty(duties) -> float:
    """The duty of the model's single motor voltage: the mean of ``[left, right]``."""
    return (0.0 + float(duties[0]) + float(duties[1])) / 2.0


def _model_matrices(robot):
    """Continuous ``A`` (5x5), ``B`` (5,), disturbance-force map ``G`` (5,) of the filter."""
    lin = linearized_model(robot)
    A = np.zeros((5, 5))
    A[:4, :4] = lin.A
    B = np.zeros(5)
    B[:4] = lin.B[:, 0]
    # a horizontal force F at the body's centre of mass: generalised forces [F, F L] on
    # [x, theta] (virtual work at (x + L sin theta)), accelerations M^-1 [1, L] F
    mb, mw, jb, jw = robot.body_mass, robot.wheel_mass, robot.body_inertia, robot.wheel_inertia
    r, L = robot.wheel_radius, robot.com_height
    M = np.array([[mb + 2 * mw + 2 * jw / r ** 2, mb * L], [mb * L, jb + mb * L ** 2]])
    acc = np.linalg.solve(M, np.array([1.0, L]))
    G = np.zeros(5)
    G[1], G[3] = acc
    return A, B, G


def discretise(A, B, G, q_force: float, q_bias: float, dt: float):
    """ZOH ``(Ad, Bd)`` and the process covariance of one step (Van Loan).

    ``Qd = int_0^dt e^(A s) Qc e^(A' s) ds`` with ``Qc = q_force G G' + q_bias e_b e_b'``
    (spectral densities: N^2/Hz, (rad/s)^2/s).
    """
    n = A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = A
    big[:n, n] = B
    e = scipy.linalg.expm(big * dt)
    Ad, Bd = e[:n, :n], e[:n, n]
    Qc = q_force * np.outer(G, G)
    Qc[4, 4] += q_bias
    vl = np.zeros((2 * n, 2 * n))
    vl[:n, :n] = -A
    vl[:n, n:] = Qc
    vl[n:, n:] = A.T
    ev = scipy.linalg.expm(vl * dt)
    Qd = ev[n:, n:].T @ ev[:n, n:]
    return Ad, Bd, 0.5 * (Qd + Qd.T)


def rts_smooth(record):
    """Fixed-interval Rauch-Tung-Striebel smoother over the steps a filter recorded.

    Parameters
    ----------
    record : list of ``(Ad, s_prior, P_prior, s_post, P_post)``
        :attr:`ModelKalman.record`: per step the transition ``Ad`` (m x m) into it, the predicted
        state (m,) and covariance (m x m) and the updated ones; ``Ad`` None starts a segment (the
        filter's start-up), which is smoothed on its own.

    Returns
    -------
    states : ndarray (n, m), covariances : ndarray (n, m, m)
        The smoothed state of every step given every measurement of its segment, past and
        future: backwards from the last step, ``C = P_post Ad' P_prior(k+1)^-1``,
        ``s = s_post + C (s(k+1) - s_prior(k+1))``, ``P = P_post + C (P(k+1) - P_prior(k+1)) C'``.
        For a linear Gaussian model this is the least-squares estimate of the whole
        trajectory; with the filter's linearisations and gating decisions it is the extended
        (fixed-decision) smoother of the same model and noise.
    """
    n = len(record)
    m = len(record[0][3]) if n else 5
    states = np.empty((n, m))
    covs = np.empty((n, m, m))
    for k in range(n - 1, -1, -1):
        _, _, _, s_post, P_post = record[k]
        if k == n - 1 or record[k + 1][0] is None:
            states[k], covs[k] = s_post, P_post
            continue
        Ad1, s_prior1, P_prior1 = record[k + 1][:3]
        C = np.linalg.solve(P_prior1, Ad1 @ P_post).T      # C = P Ad' P_prior^-1 (symmetric P)
        states[k] = s_post + C @ (states[k + 1] - s_prior1)
        covs[k] = P_post + C @ (covs[k + 1] - P_prior1) @ C.T
    return states, covs


N_STATES = 6
"""``[x, x_dot, theta, theta_dot, b, e]``: the model's four, the gyro bias, the encoder's reading
error."""
ENCODER_DECAY_PER_TICK = 6.0
"""The reading error's decorrelation per tick of travel: the initial slope of a uniform
sawtooth's autocorrelation ``1 - 6 u + 6 u^2`` (u in ticks)."""
ENCODER_READING_FLOOR = 1e-2
"""Ticks: the reading given its error is exact; this is only a numerical floor of its variance."""

REPORT_REVERSE_EDGE = 0.5
"""Where, within a tick, the edge counted going backward lies: the report's decoder (an interrupt
on the rising edge of channel A; section 5.5) counts +1 at integer ticks going forward and -1 at
half ticks going back (``bb_imu.encoder``); 0 for a full-quadrature decoder."""
RESYNC_MAX_TRAVEL = 0.25
"""Ticks per interval below which a wheel is taken as dithering (the decoder's miscounts);
only then may an edge far from the prediction move the tracker's frame."""
ENCODER_MODELS = ('edges', 'reading')
"""How the filter reads the counter: ``edges`` (the default): the position of the edge a count
change crossed, with the decoder's miscounts tracked (:class:`EdgeTracker`); ``reading``: every
reading, with its error a state ``e`` that decorrelates with travel (the earlier model)."""

COUNTER_NAMES = ('accel_rejected', 'accel_forced', 'gyro_impulses', 'command_outstanding',
                 'encoder_missing', 'encoder_late', 'encoder_edges', 'encoder_miscounts',
                 'encoder_bounds', 'encoder_resyncs')
"""Counters of :class:`ModelKalman` (kept across re-initialisations)."""


class EdgeTracker:
    """What a count change says about the wheel angle, for a decoder that miscounts.

    Let ``u`` be the wheel angle in ticks and ``c`` the counter. The decoder counts +1 where it
    crosses an integer going forward and -1 where it crosses ``n + d`` going back (``d`` =
    ``reverse_edge``). It starts at ``floor(u)``; a reversal between the two edges of a tick
    (at a phase in ``(d, 1)``) is miscounted: forward to back ``c`` loses one, back to forward
    it gains one. With ``k`` the miscounts so far, a count change locates the edge it crossed
    exactly::

        up   (c grew):    u = c - k                 (an integer edge)
        down (c fell):    u = c - k + 1 - d         (an ``n + d`` edge)

    and ``k`` can only have grown by 0 or 1 before a change up (a reversal from back to
    forward past the tick's middle, then forward over the edge) and shrunk by 0 or 1 before a
    change down: the two candidate edges are a tick apart, and the one nearer the filter's own
    angle is taken (:meth:`edge`). Between changes the angle stays within the edges on either
    side of the last one (:meth:`bounds`). No figure is tuned: ``d`` is the decoder's.
    """

    def __init__(self, reverse_edge: float = REPORT_REVERSE_EDGE):
        if not 0.0 <= reverse_edge < 1.0:
            raise ValueError(f'reverse_edge must be in [0, 1), got {reverse_edge!r}')
        self.d = float(reverse_edge)
        self.reset(None)

    def reset(self, count) -> None:
        """Start from the counter's first reading ``count`` [ticks] (``k`` = 0) or none."""
        self.count = None if count is None else float(count)
        self.k = 0.0
        self.last_up = None           # direction of the last change (None: none yet)
        self.last_edge = None         # ticks: the edge the last change crossed

    def edge(self, count: float, u_pred: float):
        """``(edge [ticks], miscounted)`` for a new reading ``count``, or None if unchanged.

        ``u_pred``: the filter's predicted angle [ticks], which picks between the two edges a
        change of direction leaves possible. ``count`` may be the mean of two counters (both
        wheels turn alike): a change by half a count is one wheel crossing the edge a sample
        before the other, and the edge is that wheel's (the count rounded in the direction of
        the change); the other wheel's change in a later sample is the same edge again.
        """
        if self.count is None:
            self.reset(count)
            return None
        if count == self.count:
            return None
        up = count > self.count
        self.count = float(count)
        count = math.ceil(count) if up else math.floor(count)    # the wheel that changed
        off = 0.0 if up else 1.0 - self.d
        step = 1.0 if up else -1.0                   # the miscount a reversal may have made
        same, other = count - self.k + off, count - (self.k + step) + off
        miscounted = abs(other - u_pred) < abs(same - u_pred)
        if miscounted:
            self.k += step
        self.last_up = up
        self.last_edge = count - self.k + off
        return self.last_edge, miscounted

    def shift(self, ticks: float) -> None:
        """Move the tracker's frame by whole ``ticks`` (``k += ticks``): the filter's own
        motion says the miscounts were not what the rule picked."""
        self.k += ticks
        if self.last_edge is not None:
            self.last_edge -= ticks

    def bounds(self):
        """``(low, high)`` [ticks]: the next edges below and above the last one crossed (the
        angle stays between them until the count changes), or None before the first change."""
        if self.last_edge is None:
            return None
        u = self.last_edge + (1e-9 if self.last_up else -1e-9)
        return math.floor(u - self.d) + self.d, math.floor(u) + 1.0


PLAY_FRACTION_STEPS = 20
"""The engaged fraction of a step is taken to 1/20 (5 % of a step's torque; the matrices of
each fraction are computed once)."""


class DrivePlay:
    """The gearbox's play between the motor side and the wheel, for a motor side of no inertia.

    The sim's gearmotor (``bb_sim.motor``, docs/simulator.md) has a dead band of total width
    ``B`` between the gearbox's output (the motor side) and the wheel; the encoder reads the
    wheel. Engaged on one side (``side = +-1``) the motor drives the wheel with
    ``tau = c (w_free - w)`` (``w`` the wheel's speed relative to the body, ``w_free`` the speed
    the motor turns at without load under the voltage: ``tau`` is zero there); the contact holds
    while ``side * tau >= 0`` and opens when the torque reverses. Free, wheel and body get no
    motor torque (the motor side's inertia, reflected to the output, is a tenth of a wheel's and
    its time constant ``J_m / c`` 0.1 ms, so it takes ``w_free`` at once: the filter neglects it)
    and the gap ``g = phi_motor - phi_wheel`` (``|g| <= B / 2``) moves at ``w_free - w`` until
    it closes on a side.

    :meth:`step` advances the play over one sample interval and returns the fraction of it
    spent engaged; the filter's prediction takes the motor's torque for that fraction only.
    The gap is uncertain: at the start uniform over the band (std ``B / sqrt(12)``), and while
    free by the filter's wheel-speed error integrated over the time (its std ``sigma_w`` times
    the time, taken fully correlated); engaged it is known (``+-B / 2``). That makes the moment
    of engagement, and so the torque of the step, uncertain: :attr:`fraction_std`.
    """

    def __init__(self, backlash: float):
        self.half = 0.5 * float(backlash)
        self.reset()

    def reset(self) -> None:
        """Gap unknown within the band (mean centred, the sim's reset), not in contact."""
        self.gap = 0.0
        self.side = 0
        self.gap_std = 2.0 * self.half / math.sqrt(12.0)
        self.fraction_std = 0.0

    @property
    def active(self) -> bool:
        return self.half > 0.0

    def step(self, w_free: float, w: float, w_std: float, dt: float) -> float:
        """Advance by ``dt`` [s]; the fraction of it engaged, in [0, 1].

        ``w_free`` [rad/s]: the motor side's no-load speed under the step's voltage; ``w``,
        ``w_std`` [rad/s]: the wheel's speed relative to the body and its std at the start.
        """
        self.fraction_std = 0.0
        if not self.active:
            return 1.0
        rate = w_free - w                       # tau = c (w_free - w); the gap's rate when free
        if self.side != 0:
            if self.side * rate >= 0.0:
                return 1.0
            self.side = 0                       # the torque reversed: the contact opens
            self.gap_std = 0.0
        if rate == 0.0:
            return 0.0
        dist = (self.half - self.gap) if rate > 0.0 else (self.gap + self.half)
        t_close = dist / abs(rate)
        t_std = self.gap_std / abs(rate)

        def engaged(t):                          # the step's fraction engaged, closing at t
            return min(1.0, max(0.0, (dt - t) / dt))
        self.fraction_std = 0.5 * (engaged(t_close - t_std) - engaged(t_close + t_std))
        if t_close >= dt:
            self.gap += rate * dt
            self.gap_std += w_std * dt
            return 0.0
        self.side = 1 if rate > 0.0 else -1
        self.gap = self.side * self.half
        self.gap_std = 0.0
        return (dt - t_close) / dt


_EYE = np.eye(N_STATES)
_EYE.flags.writeable = False
_H_GYRO = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 0.0]])      # rate = theta_dot + b
_H_GYRO.flags.writeable = False


class ModelKalman(TiltEstimator):
    """Full-state Kalman filter (``[x, x_dot, theta, theta_dot, b, e]``), stationary start-up.

    Parameters
    ----------
    robot : RobotParams-like
        The robot's parameters (``bb_description``/``bb_sim`` ``RobotParams``: masses, inertias,
        motor constants, ``imu_height``, ``supply_voltage``, ``gravity``).
    noise : ModelKalmanNoise
        The stated figures (defaults: datasheet, seed, encoder, model uncertainty).
    gate : float
        Chi-square gate per measured component (1 dof); 2 components get ``2 gate``.
    max_rejections : int
        Rejected samples of one kind in a row after which the next one is used.
    command_timeout : float
        s; a command older than this counts as 0 V.
    command_delay : float
        s (>= 0): the longest a command may take from its sample to the motors. The filter
        predicts each interval with the newest command from its start, but live the motors get
        it some unknown time into the interval (up to ``command_delay``; after the next sample
        when the answer is late): over a step of ``dt`` the voltage then differs from the
        model's by the command's change ``dV`` times an unknown fraction ``u`` of the step,
        uniform on ``[0, command_delay / dt]`` (the old command acting for ``min(u, 1)`` of
        the step), whose mean square in volts joins ``voltage_sigma^2`` for that step
        (:meth:`voltage_variance`). A step taken before any command came since the last one
        (the answer is late: ``command_outstanding``) adds a third of the running mean square
        change between commands, for a new command the filter does not know yet. 0 (default;
        lockstep, the batch path): the stated figure alone. Live: :data:`LIVE_COMMAND_DELAY`.
    init_samples, init_max_rate_std
        Stationary start-up (:class:`~bb_kalman.estimator.TiltEstimator`).
    encoder_model : {'edges', 'reading'}
        How the counter is read (:data:`ENCODER_MODELS`).
    reverse_edge : float
        The decoder's backward edge within a tick (:data:`REPORT_REVERSE_EDGE`).
    motor_dead_zone, gear_backlash : float
        The robot's drive train (:class:`bb_description.drive_train.DriveTrain`; 0, 0: ideal
        motors, the robot the launcher simulates by default): the voltage the filter predicts
        with is the drive's (:func:`~bb_description.drive_train.motor_voltage`), and the
        gearbox's play is :class:`DrivePlay`.

    Feed the other sensors before each IMU sample: :meth:`set_command` when a command arrives,
    :meth:`set_wheel_angle` with the newest encoder angle read at or before the coming sample's
    stamp and its age (used once). A reading that arrives only after its sample was stepped
    goes in with :meth:`late_wheel_angle` (counted ``encoder_late``).
    """

    def __init__(self, robot, noise: ModelKalmanNoise | None = None, gate: float = DEFAULT_GATE,
                 max_rejections: int = DEFAULT_MAX_REJECTIONS,
                 command_timeout: float = DEFAULT_COMMAND_TIMEOUT,
                 command_delay: float = 0.0,
                 init_samples: int = DEFAULT_INIT_SAMPLES,
                 init_max_rate_std: float = DEFAULT_INIT_MAX_RATE_STD,
                 encoder_model: str = 'edges', reverse_edge: float = REPORT_REVERSE_EDGE,
                 motor_dead_zone: float = 0.0, gear_backlash: float = 0.0):
        if encoder_model not in ENCODER_MODELS:
            raise ValueError(f'encoder_model must be one of {ENCODER_MODELS}, got '
                             f'{encoder_model!r}')
        self.encoder_model = encoder_model
        self.edges = EdgeTracker(reverse_edge)
        self.robot = robot
        self.noise = noise or ModelKalmanNoise()
        self.gate = _positive('gate', gate)
        self.max_rejections = int(_positive('max_rejections', max_rejections))
        self.command_timeout = _positive('command_timeout', command_timeout)
        command_delay = float(command_delay)
        if not (math.isfinite(command_delay) and command_delay >= 0.0):
            raise ValueError(f'command_delay must be finite and >= 0 s, got {command_delay!r}')
        self.command_delay = command_delay
        self._A, self._B, self._G = _model_matrices(robot)
        # the model with the motors disengaged (the gear's play): tau = kv V - kw phi_dot is
        # B (V - kw / kv phi_dot), so A0 = A + B kw / kv [0, 1/r, 0, -1, 0]
        kv, kw = _motor_coefficients(robot)
        self._speed_per_volt = kv / kw                 # the motor's no-load speed per volt
        self._phi_dot = np.array([0.0, 1.0 / robot.wheel_radius, 0.0, -1.0, 0.0])
        self._A0 = self._A + np.outer(self._B, self._phi_dot) / self._speed_per_volt
        self._cache = {}
        self.set_drive(motor_dead_zone, gear_backlash)
        self._duty = 0.0
        self._wheel = None              # encoder angle for the next sample (consumed)
        self._wheel_age = 0.0           # s: how long before that sample it was read
        self._wheel_last = 0.0          # the newest encoder angle (start-up position)
        self.counters = dict.fromkeys(COUNTER_NAMES, 0)
        self.record = None
        """None, or a list to which every step appends ``(Ad, s_prior, P_prior, s_post, P_post)``
        (the start of a segment: ``Ad`` None) for :func:`rts_smooth`; off by default."""
        super().__init__(init_samples, init_max_rate_std)

    @classmethod
    def from_params(cls, robot, **kw):
        """Build from flat keyword values: :class:`ModelKalmanNoise` fields and the others."""
        names = {f.name for f in dataclasses.fields(ModelKalmanNoise)}
        noise = ModelKalmanNoise(**{k: kw.pop(k) for k in list(kw) if k in names})
        return cls(robot, noise=noise, **kw)

    def set_drive(self, motor_dead_zone: float | None = None,
                  gear_backlash: float | None = None) -> None:
        """The robot's drive train (:class:`~bb_description.drive_train.DriveTrain`); a new
        backlash restarts the play (gap unknown, not in contact)."""
        old = getattr(self, 'drive', DriveTrain())
        self.drive = DriveTrain(
            dead_zone=old.dead_zone if motor_dead_zone is None else motor_dead_zone,
            backlash=old.backlash if gear_backlash is None else gear_backlash)
        if getattr(self, 'play', None) is None or self.play.half != 0.5 * self.drive.backlash:
            self.play = DrivePlay(self.drive.backlash)

    def set_noise(self, **changes) -> None:
        """Change stated figures (:class:`ModelKalmanNoise` fields) at run time."""
        self.noise = dataclasses.replace(self.noise, **changes)
        self._cache.clear()

    # -- inputs from the other sensors ------------------------------------------------------
    def set_command(self, duty: float) -> None:
        """The motor command just sent (duty, mean of both wheels, clamped to [-1, 1])."""
        duty = float(duty)
        if not math.isfinite(duty):
            raise ValueError(f'duty must be finite, got {duty!r}')
        duty = max(-1.0, min(1.0, duty))
        if self._cmd_t is not None:     # the commands' step change, mean square (for live)
            dv = (duty - self._duty) * self.robot.supply_voltage
            self._dv2 = dv * dv if self._dv2 is None else \
                self._dv2 + DV2_WEIGHT * (dv * dv - self._dv2)
        self._duty = duty
        self._cmd_t = self._t
        self._cmd_fresh = True

    def set_wheel_angle(self, phi: float, age: float = 0.0) -> None:
        """Encoder angle [rad] (mean of both wheels, relative to the body) for the next sample,
        read ``age`` seconds before that sample's stamp (0: the same instant, as the simulated
        encoders; a robot's encoder driver stamps with its own clock). The measurement is of
        the angle at that earlier instant, ``phi - age phi_dot``."""
        phi, age = float(phi), float(age)
        if not math.isfinite(phi):
            raise ValueError(f'wheel angle must be finite, got {phi!r}')
        if not (math.isfinite(age) and age >= 0.0):
            raise ValueError(f'wheel angle age must be finite and >= 0 s, got {age!r}')
        self._wheel = phi
        self._wheel_age = age
        self._wheel_last = phi

    def late_wheel_angle(self, phi: float, age: float = 0.0) -> bool:
        """An encoder angle that arrived after its sample was stepped: read ``age`` s before the
        newest sample (0: that sample's own reading), used now on the state of that sample, as
        the encoder update of :meth:`step_sample` would have (the estimate already published
        for it went without). Before the start-up is over it only becomes the newest reading.
        Returns whether it was used (counted ``encoder_late``)."""
        self.set_wheel_angle(phi, age)
        if not self.initialised or self._last_dt is None:
            self._wheel = None
            return False
        self.counters['encoder_late'] += 1
        self._encoder_update(self._last_dt)
        if self.record is not None:
            self.record[-1][3:] = [self.s.copy(), self.P.copy()]
        return True

    def voltage_variance(self, V: float, dt: float) -> float:
        """Variance [V^2] of the voltage the motors got over the step of ``dt`` that the filter
        predicts with ``V``: the stated ``voltage_sigma^2``, plus, with ``command_delay``, the
        unknown moment the command changed from the previous step's (``command_delay``)."""
        var = self.noise.voltage_sigma ** 2
        if self.command_delay > 0.0:
            m = self.command_delay / dt
            dv = V - self._v_last
            # E[min(u, 1)^2] for u ~ U[0, m]: the fraction of the step the old command acted
            share = m * m / 3.0 if m <= 1.0 else (m - 2.0 / 3.0) / m
            var += dv * dv * share
            if self._dv2 is not None and self._outstanding():
                # the answer to the last sample has not come: a new command unknown to the
                # filter may have acted for part of the step, by a typical change of command
                var += self._dv2 / 3.0
        return var

    def _outstanding(self) -> bool:
        """Whether commands flow but none came since the last step (the answer is late)."""
        return not self._cmd_fresh and self._cmd_t is not None and \
            self._t - self._cmd_t <= self.command_timeout + 1e-9

    @property
    def voltage(self) -> float:
        """The voltage the filter takes as applied from now on [V]."""
        if self._cmd_t is None or self._t - self._cmd_t > self.command_timeout + 1e-9:
            return 0.0
        return self.drive.voltage(self._duty, self.robot.supply_voltage)

    # -- TiltEstimator ----------------------------------------------------------------------
    def reset(self) -> None:
        super().reset()
        self.s = np.zeros(N_STATES)
        self.P = np.eye(N_STATES)
        self._t = 0.0
        self._cmd_t = None
        self._cmd_fresh = False         # a command came since the last step
        self._dv2 = None                # V^2: mean square change from one command to the next
        self._wheel = None
        self._wheel_age = 0.0
        self._last_dt = None            # s: the newest step's interval (a late encoder update)
        self._v_last = 0.0              # V: the voltage the newest step predicted with
        self._rej = {'accel': 0}
        self.innovation_accel = np.zeros(2)
        self.held = False
        """True from the stationary start-up until the sensors first show motion: the body is
        held (a hand, a stand), not the free body of the model."""
        self._wheel_held = None
        self.edges.reset(None)
        self.play.reset()
        self.engaged = 1.0
        """The fraction of the last step the drive was engaged (1 without play)."""

    def start(self, stats: StationaryStats) -> None:
        r = self.robot.wheel_radius
        dt = 0.005
        tick = self.noise.encoder_tick
        n = stats.n
        self.initialise(stats.theta_acc, stats.bias)
        self.s[0] = r * (self._wheel_last + stats.theta_acc)
        edges = self.encoder_model == 'edges'
        if edges:       # the counter starts at floor(u): the angle is half a tick above it
            self.edges.reset(self._ticks(self._wheel_last))
            self.s[0] += 0.5 * r * tick
        # held still: position from the encoder, speeds zero to the gyro's noise, angle and
        # bias as good as the mean of n samples
        v_speed, v_rate = self._held_speed_variances(dt)
        self.P = np.diag([(r * tick) ** 2 / (12.0 if edges else 1.0), v_speed,
                          max(stats.theta_acc_var, self.noise.accel_variance(dt) / 96.0) / n,
                          v_rate, max(stats.rate_var, self.noise.gyro_variance(dt)) / n,
                          self.noise.encoder_variance()])
        self.held = True
        self._wheel_held = self._wheel_last
        self._record(None, self.s, self.P)

    def _held_speed_variances(self, dt: float):
        """Variances of the speed [(m/s)^2] and the tilt rate [(rad/s)^2] of a held body: a
        hundredth of a wheel radian per second, and the gyro's noise per sample."""
        return (self.robot.wheel_radius * 1e-2) ** 2, self.noise.gyro_variance(dt)

    def _held_matrices(self, dt: float):
        """``(Ad, Bd, Qd)`` of a held body: travel and tilt stay, speeds are zero to their
        held variances, the command moves nothing, the bias walks."""
        v_speed, v_rate = self._held_speed_variances(dt)
        Ad = np.diag([1.0, 0.0, 1.0, 0.0, 1.0])
        Qd = np.diag([0.0, v_speed, 0.0, v_rate, self.noise.bias_walk ** 2 * dt])
        return Ad, np.zeros(5), Qd

    def _step_matrices(self, dt: float, engaged: float = 1.0):
        """``(Ad, Bd, Qd)`` of one step of the whole state (the encoder's reading error
        appended to the model's, or the held body's, five), the drive engaged for the fraction
        ``engaged`` of it (:meth:`_matrices`).

        The reading error ``e`` (rad) of a counter is a sawtooth of the wheel angle: constant
        while the wheel stands, new after a tick of travel. Its autocorrelation over a travel
        ``u`` ticks is ``1 - 6 u + 6 u^2`` (a uniform sawtooth), whose initial decay ``e^(-6 u)``
        the filter takes: ``e' = rho e + w``, ``rho = exp(-6 |dphi| / tick)`` with ``|dphi|`` the
        predicted travel of the step, ``var(w) = var(e) (1 - rho^2)``.
        """
        edges = self.encoder_model == 'edges'
        if edges:               # e is not measured: the step's matrices depend on dt alone
            key = ('step', round(dt * 1e7), self.held,
                   PLAY_FRACTION_STEPS if engaged >= 1.0 else
                   round(engaged * PLAY_FRACTION_STEPS))
            m = self._cache.get(key)
            if m is not None:
                return m
        Ad5, Bd5, Qd5 = self._held_matrices(dt) if self.held else self._matrices(dt, engaged)
        r, tick = self.robot.wheel_radius, self.noise.encoder_tick
        travel = 0.0 if self.held else abs(self.s[1] / r - self.s[3]) * dt
        # edges: e is not measured (its variance stays, it couples to nothing)
        rho = 1.0 if self.encoder_model == 'edges' else \
            math.exp(-ENCODER_DECAY_PER_TICK * travel / tick)
        Ad = np.zeros((N_STATES, N_STATES))
        Ad[:5, :5] = Ad5
        Ad[5, 5] = rho
        Qd = np.zeros((N_STATES, N_STATES))
        Qd[:5, :5] = Qd5
        Qd[5, 5] = self.noise.encoder_variance() * (1.0 - rho * rho)
        m = Ad, np.append(Bd5, 0.0), Qd
        if edges:
            self._cache_put(key, m)
        return m

    def _moves(self, rate: float, dt: float) -> bool:
        """Whether a held body moves in this sample: the gyro's rate beyond the gate against
        a still body (rate = bias), or the encoder a count or more from its held reading."""
        S = self.P[4, 4] + self._held_speed_variances(dt)[1] + self.noise.gyro_variance(dt)
        nu = rate - self.s[4]
        if nu * nu > self.gate * S:
            return True
        return self._wheel is not None and self._wheel_held is not None and \
            abs(self._wheel - self._wheel_held) >= 0.5 * self.noise.encoder_tick

    def initialise(self, theta: float, bias: float) -> None:
        self.s = np.array([0.0, 0.0, float(theta), 0.0, float(bias), 0.0])
        self.P = np.diag([1e-6, 1e-4, 1e-4, 1e-4, 1e-4, self.noise.encoder_variance()])
        self._initialised = True

    def _record(self, Ad, s_prior, P_prior) -> None:
        if self.record is not None:
            self.record.append([Ad, s_prior.copy(), P_prior.copy(), self.s.copy(), self.P.copy()])

    def _matrices(self, dt: float, engaged: float = 1.0):
        """``(Ad, Bd, Qd)`` of the model over ``dt``, the drive engaged for the fraction
        ``engaged`` of it (to 1 / :data:`PLAY_FRACTION_STEPS`): the generator
        ``A0 + f (A - A0)``, input ``f B`` (the motor's torque for that fraction of the step)."""
        level = PLAY_FRACTION_STEPS if engaged >= 1.0 else round(engaged * PLAY_FRACTION_STEPS)
        key = (round(dt * 1e7), level)
        m = self._cache.get(key)
        if m is None:
            if level == PLAY_FRACTION_STEPS:
                A, B = self._A, self._B
            else:
                f = level / PLAY_FRACTION_STEPS
                A, B = self._A0 + f * (self._A - self._A0), f * self._B
            m = discretise(A, B, self._G, self.noise.force_density ** 2,
                           self.noise.bias_walk ** 2, dt)
            self._cache_put(key, m)
        return m

    def _cache_put(self, key, m) -> None:
        """Keep matrices for reuse (read only: callers never change them in place)."""
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[key] = m

    def _update(self, nu, H, R, kind: str | None, dof: int):
        """Measurement update with the innovation ``nu`` (gated when ``kind`` is given)."""
        P = self.P
        S = H @ P @ H.T + R                              # S = H P H' + R
        # one component: 1 / S (what LAPACK's inverse of a 1 x 1 matrix gives, to the bit)
        Sinv = 1.0 / S if len(S) == 1 else np.linalg.inv(S)
        nis = float(nu @ Sinv @ nu)
        if kind is not None:
            if nis > self.gate * dof and self._rej[kind] < self.max_rejections:
                self._rej[kind] += 1
                self.counters[kind + '_rejected'] += 1
                return nis
            if nis > self.gate * dof:
                self.counters[kind + '_forced'] += 1
            self._rej[kind] = 0
        K = P @ H.T @ Sinv                               # K = P H' S^-1
        self.s = self.s + K @ nu
        IKH = _EYE - K @ H                     # Joseph form: P = (I-KH) P (I-KH)' + K R K'
        self.P = IKH @ P @ IKH.T + K @ R @ K.T
        return nis

    def step_sample(self, rate: float, ax: float, az: float, dt: float) -> None:
        if self.held and self._moves(rate, dt):
            self.held = False                            # released (or pushed off the stand)
        V = 0.0 if self.held else self.voltage
        engaged, fraction_std = 1.0, 0.0
        if self.play.active and self.held:
            # held, the wheels stand on the ground while the motor side moves in its play
            self.play.step(self.voltage * self._speed_per_volt, 0.0, 0.0, dt)
        elif self.play.active:
            # the gear's play: the part of the interval the motor drove the wheel
            w = float(self._phi_dot @ self.s[:5])                 # phi_dot = x_dot / r - th_dot
            w_std = math.sqrt(max(0.0, float(self._phi_dot @ self.P[:5, :5] @ self._phi_dot)))
            engaged = self.play.step(V * self._speed_per_volt, w, w_std, dt)
            fraction_std = self.play.fraction_std
            torque_volts = V - w / self._speed_per_volt           # tau = kv (V - kw/kv phi_dot)
        self.engaged = engaged
        Ad, Bd, Qd = self._step_matrices(dt, engaged)
        # predict over the last interval with the voltage applied in it
        self.s = Ad @ self.s + Bd * V                    # s = Ad s + Bd V
        v_var = self.voltage_variance(V, dt)
        if self._outstanding():
            self.counters['command_outstanding'] += 1
        self._cmd_fresh = False
        self._v_last = V
        self.P = Ad @ self.P @ Ad.T + Qd + np.outer(Bd, Bd) * v_var
        if fraction_std > 0.0:
            # the moment of engagement is uncertain: the step's torque by fraction_std of it
            Bd1 = self._step_matrices(dt, 1.0)[1]
            self.P += np.outer(Bd1, Bd1) * (fraction_std * torque_volts) ** 2
        self._t += dt
        self._last_dt = dt
        nz = self.noise
        # gyro: rate = theta_dot + b; a jump beyond the gate is an impulse (push, impact)
        Hg = _H_GYRO
        Rg = np.array([[nz.gyro_variance(dt)]])
        nu = np.array([rate - self.s[3] - self.s[4]])
        S = float(self.P[3, 3] + 2.0 * self.P[3, 4] + self.P[4, 4] + Rg[0, 0])
        if not self.held and nu[0] * nu[0] > self.gate * S:
            self.counters['gyro_impulses'] += 1
            self._impulse(nu[0])
        if self.record is not None:     # the prior (an impulse's covariance included)
            self._record(Ad, self.s, self.P)
        self._update(nu, Hg, Rg, None, 1)
        if self._wheel is not None:
            self._encoder_update(dt)
        else:
            self.counters['encoder_missing'] += 1
        # accelerometer: f = [a cos th + h th_dd - g sin th, a sin th + g cos th - h th_d^2]
        f, Ha, bv = self.predicted_specific_force(
            self.s, V, free=not self.held,
            engaged=not self.play.active or self.play.side != 0)
        # the voltage error enters the measured acceleration directly as well
        bv = bv * (nz.voltage_sigma if self.command_delay == 0.0 else math.sqrt(v_var))
        Ra = np.eye(2) * nz.accel_variance(dt) + np.outer(bv, bv)
        self.innovation_accel = np.array([ax, az]) - f
        self._update(self.innovation_accel, Ha, Ra, 'accel', 2)
        if self.record is not None:
            self.record[-1][3:] = [self.s.copy(), self.P.copy()]

    def _encoder_update(self, dt: float) -> None:
        """The encoder's measurement update with the pending reading (consumed): by its edges,
        or as a reading ``x / r - theta - e`` (the reading error ``e`` a state); a reading
        ``age`` old measures the angle ``age phi_dot`` earlier."""
        if self.encoder_model == 'edges':
            self._edge_update(dt)
        else:
            r, age = self.robot.wheel_radius, self._wheel_age
            He = np.array([[1.0 / r, -age / r, -1.0, age, 0.0, -1.0]])
            nu = np.array([self._wheel - (self.s[0] / r - self.s[2] - self.s[5])
                           + age * (self.s[1] / r - self.s[3])])
            Re = (ENCODER_READING_FLOOR * self.noise.encoder_tick) ** 2
            self._update(nu, He, np.array([[Re]]), None, 1)
        self._wheel = None

    def _ticks(self, phi: float) -> float:
        """A counted wheel angle [rad] in ticks, to half a tick (the mean of two counters)."""
        return round(2.0 * phi / self.noise.encoder_tick) / 2.0

    def _edge_update(self, dt: float) -> None:
        """Encoder update from the counter's edges (:class:`EdgeTracker`).

        A count change crossed its edge somewhere in the last interval: at the sample the
        angle is past it by ``phi_dot dt`` times a uniform fraction, so the measurement is
        ``phi - phi_dot dt / 2 = edge`` with the variance ``(phi_dot dt)^2 / 12``; past a tick
        of travel in the interval (several counts) the last edge is within the last tick:
        ``phi -+ tick / 2 = edge``, variance ``tick^2 / 12``. While the wheel dithers (less than
        :data:`RESYNC_MAX_TRAVEL` of a tick per interval, where the decoder miscounts), an edge
        beyond the gate and more than half a tick from the prediction means the tracker's
        miscount count is wrong, not the filter's motion: its frame is moved by the whole ticks
        that put the edge nearest the prediction (``encoder_resyncs``). Without a
        change the angle is only known to lie between the neighbouring edges: a prediction
        beyond one is put back on it.
        """
        r, tick, age = self.robot.wheel_radius, self.noise.encoder_tick, self._wheel_age
        phid = self.s[1] / r - self.s[3]
        phi = self.s[0] / r - self.s[2] - age * phid     # phi = x / r - theta, age s before
        floor = (ENCODER_READING_FLOOR * tick) ** 2
        ev = self.edges.edge(self._ticks(self._wheel), phi / tick)
        if ev is not None:
            edge, miscounted = ev
            self.counters['encoder_edges'] += 1
            self.counters['encoder_miscounts'] += int(miscounted)
            if abs(phid) * dt < tick:
                H = np.array([[1.0 / r, -0.5 * dt / r - age / r, -1.0, 0.5 * dt + age, 0.0, 0.0]])
                nu = np.array([edge * tick - (phi - 0.5 * phid * dt)])
                R = (phid * dt) ** 2 / 12.0 + floor
            else:
                H = np.array([[1.0 / r, -age / r, -1.0, age, 0.0, 0.0]])
                nu = np.array([edge * tick - (phi - math.copysign(0.5 * tick, phid))])
                R = tick * tick / 12.0 + floor
            S = float(H[0] @ self.P @ H[0]) + R          # S = H P H' + R
            if nu[0] * nu[0] > self.gate * S and abs(nu[0]) > 0.5 * tick \
                    and abs(phid) * dt < RESYNC_MAX_TRAVEL * tick:
                ticks = float(round(nu[0] / tick))
                self.edges.shift(ticks)
                nu = nu - ticks * tick
                self.counters['encoder_resyncs'] += 1
            self._update(nu, H, np.array([[R]]), None, 1)
            return
        b = self.edges.bounds()
        if b is None:
            return
        lo, hi = b[0] * tick, b[1] * tick
        if lo <= phi <= hi:
            return
        self.counters['encoder_bounds'] += 1
        H = np.array([[1.0 / r, -age / r, -1.0, age, 0.0, 0.0]])
        nu = np.array([(lo if phi < lo else hi) - phi])
        self._update(nu, H, np.array([[floor]]), None, 1)

    def predicted_specific_force(self, s, voltage: float, free: bool = True,
                                 engaged: bool = True):
        """What the accelerometer measures in state ``s`` under ``voltage``, and its Jacobians.

        Returns ``f`` (2,) = ``[a cos th + h th_dd - g sin th, a sin th + g cos th - h th_d^2]``
        [m/s^2] with ``a, th_dd`` the rows of ``A s + B V`` (0 for a held body, ``free``
        False; the model without the motors, ``A0 s``, while the gear's play is open,
        ``engaged`` False); ``df/ds`` (2 x len(s)); ``df/dV`` (2,).
        """
        h, g = self.robot.imu_height, self.robot.gravity
        if not free:
            A, B = np.zeros((5, 5)), np.zeros(5)
        elif engaged:
            A, B = self._A, self._B
        else:
            A, B = self._A0, np.zeros(5)
        a = float(A[1] @ s[:5] + B[1] * voltage)
        thdd = float(A[3] @ s[:5] + B[3] * voltage)
        th, thd = s[2], s[3]
        c, sn = math.cos(th), math.sin(th)
        f = np.array([a * c + h * thdd - g * sn, a * sn + g * c - h * thd * thd])
        Ha = np.zeros((2, len(s)))
        Ha[0, :5] = c * A[1] + h * A[3]
        Ha[1, :5] = sn * A[1]
        Ha[0, 2] += -a * sn - g * c
        Ha[1, 2] += a * c - g * sn
        Ha[1, 3] += -2.0 * h * thd
        return f, Ha, np.array([c * B[1] + h * B[3], sn * B[1]])

    def _impulse(self, nu_rate: float) -> None:
        """Covariance of an unknown impulse that changes the rate by about ``nu_rate``.

        A horizontal impulse J at height z changes ``[x_dot, theta_dot]`` by ``M^-1 [1, z] J``;
        with z unknown along the body, the rate and speed get independent variances of the
        innovation's size (the speed scaled by the centre-of-mass height).
        """
        v = nu_rate * nu_rate
        L = self.robot.com_height
        self.P[3, 3] += v
        self.P[1, 1] += v * L * L

    # -- read-outs --------------------------------------------------------------------------
    @property
    def angle(self) -> float:
        return float(self.s[2])

    @property
    def bias(self) -> float:
        return float(self.s[4])

    @property
    def angle_variance(self) -> float:
        return float(self.P[2, 2])

    @property
    def bias_variance(self) -> float:
        return float(self.P[4, 4])

    @property
    def rate(self) -> float:
        """Estimated tilt rate [rad/s]."""
        return float(self.s[3])
