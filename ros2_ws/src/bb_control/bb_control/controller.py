"""The balance controller core: LQR or PID, switchable at run time, bumpless, with safety.

Pure Python (no rclpy); the node ``controller_node`` only translates messages into calls of
:meth:`BalanceController.step` and :meth:`BalanceController.check_timeout`.

Per sample the core gets the estimated tilt ``theta`` [rad] and its rate ``theta_dot`` [rad/s]
(bias-corrected gyro), the mean wheel angle ``phi`` [rad] and speed ``phi_dot`` [rad/s] of both
wheels RELATIVE TO THE BODY (encoders), and the sample time ``t`` [s]. It forms
``x = r (phi + theta)`` and ``x_dot = r (phi_dot + theta_dot)`` and returns the duty in [-1, 1]
(the same for both wheels). With ``speed_source='observer'`` (the default) ``x``, ``x_dot`` and
``theta`` are replaced by those of :class:`bb_control.observer.StateObserver` (encoder angle,
applied voltage and model; the estimator's tilt and rate with their offsets removed); the
safety checks use the estimator's tilt.

Latency (``latency_compensation``, on by default; :mod:`bb_control.latency`): given a ``clock``
(the node's), the core measures each estimate's age when it steps and, from half a period on,
carries the state forward to now with the model and the voltages it sent meanwhile, so that
live the command fits the state it acts on. Without a clock (the batch path) or in lockstep
(the sim waits: the age is 0) nothing changes.

Safety, in this order, each cut sets the duty to 0, resets the controllers and records a reason:

1. a non-finite input -> ``'non-finite input'``;
2. ``|theta| > fall_angle`` -> fallen (disarmed) ``'fallen'``; the motors stay off until
   ``|theta| <= rearm_angle`` (hysteresis), when the controller re-arms from a reset state and
   holds the position where it re-armed;
3. not armed yet (never within ``rearm_angle``) -> ``'not armed'``; before the sample time
   ``arm_time`` [s] (default 0: no wait) it does not arm at all -> ``'waiting for arm_time'``;
   for ``arm_delay`` [s] after it first became ready (:attr:`ready`) it does not arm either ->
   ``'waiting for arm_delay'``: the hand that holds the body until the graph is ready lets go
   ``release_time`` after it (the sim's rule), and a controller that drove against the held
   body would wind its observer up and kick the robot at the release (docs/control.md), so
   the default ``arm_delay`` equals the sim's default ``release_time``;
4. the newest estimate older than ``input_timeout`` (:meth:`check_timeout`, called by the node's
   watchdog and by its joint-state handler) -> ``'stale estimate'`` (or ``'no estimate'``).

Mode switch (``set_mode``) is bumpless: the incoming PID's integral is initialised so that its
output equals the outgoing controller's last voltage; whatever it cannot absorb (and the whole
jump when switching to the stateless LQR) is added as an offset that decays linearly to zero
over ``blend_time`` seconds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bb_control import lqr as lqr_mod
from bb_control.latency import CommandHistory, LatencyPredictor
from bb_description.linear_model import linearized_model
from bb_control.observer import DEFAULT_COMMAND_GATE, StateObserver
from bb_control.pid import PidGains, TiltPid

MODES = ('lqr', 'pid')
SPEED_SOURCES = ('observer', 'encoder')

# Defaults (the node's parameter defaults and config/controller.yaml are these).
DEFAULT_FALL_ANGLE = 0.785
DEFAULT_REARM_ANGLE = 0.175
DEFAULT_INPUT_TIMEOUT = 0.05
DEFAULT_ARM_TIME = 0.0
DEFAULT_ARM_DELAY = 0.3     # s: the node's (and batch path's) default, the sim's release_time
DEFAULT_CONTROL_PERIOD = 0.005
DEFAULT_BLEND_TIME = 0.2
DEFAULT_LQR_Q_DIAG = lqr_mod.DEFAULT_Q_DIAG
DEFAULT_LQR_R = lqr_mod.DEFAULT_R
DEFAULT_LQR_DISCRETE = True
# The state the controllers use: 'observer' (travel, speed and tilt from the model, the applied
# voltage, the encoder angle and the estimate with its offsets removed, bb_control/observer.py)
# or 'encoder' (the estimated tilt, r (phi_dot + theta_dot) from the encoders' speed).
DEFAULT_SPEED_SOURCE = 'observer'
# Carry the state forward by the estimate's age when it steps (bb_control/latency.py): live, the
# loop's latency otherwise topples the robot (docs/control.md, "Latency"); in lockstep the age is 0.
DEFAULT_LATENCY_COMPENSATION = True
# PID retuned on the batch path with the observer's state (docs/control.md, "Tuning the PID"):
# the centre of a region of (kp, kd) where none of the start-up variants falls.
DEFAULT_PID = dict(kp=70.0, ki=10.0, kd=3.0, i_limit=0.2, k_x=0.15, k_v=0.6, max_tilt_ref=0.1)

_REAL = (int, float)         # the input types step() takes (bool and numpy float64 included)
_isfinite = math.isfinite

#: Cut reasons that mean the controller lacks valid input (it is not ready, see ``ready``).
INPUT_CUTS = ('no estimate', 'stale estimate', 'non-finite input')


@dataclasses.dataclass
class SafetyLimits:
    """Safety limits (rad, rad, s, s). ``rearm_angle < fall_angle``; all finite, > 0 but
    ``arm_time`` (sample time before which the controller does not arm) and ``arm_delay``
    (time after it first became ready before which it does not arm), >= 0."""

    fall_angle: float = DEFAULT_FALL_ANGLE
    rearm_angle: float = DEFAULT_REARM_ANGLE
    input_timeout: float = DEFAULT_INPUT_TIMEOUT
    arm_time: float = DEFAULT_ARM_TIME
    arm_delay: float = 0.0      # the core on its own arms at once; the node: DEFAULT_ARM_DELAY

    def __post_init__(self) -> None:
        for name in ('fall_angle', 'rearm_angle', 'input_timeout', 'arm_time', 'arm_delay'):
            v = getattr(self, name)
            zero_ok = name in ('arm_time', 'arm_delay')
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0 or (v == 0 and not zero_ok):
                bound = '>= 0' if zero_ok else '> 0'
                raise ValueError(f'{name} must be a finite number {bound}, got {v!r}')
            setattr(self, name, float(v))
        if self.rearm_angle >= self.fall_angle:
            raise ValueError(f'rearm_angle ({self.rearm_angle}) must be smaller than '
                             f'fall_angle ({self.fall_angle})')
        if self.fall_angle > math.pi / 2:
            raise ValueError(f'fall_angle must be <= pi/2 rad, got {self.fall_angle}')


def lqr_gain(robot, q_diag=DEFAULT_LQR_Q_DIAG, r=DEFAULT_LQR_R,
             period: float | None = DEFAULT_CONTROL_PERIOD) -> np.ndarray:
    """LQR gain (shape (4,), V per SI state unit) of the model of ``robot``.

    Discrete-time (ZOH at ``period``) unless ``period`` is None (continuous-time).
    """
    model = linearized_model(robot)
    if period is None:
        return lqr_mod.design_continuous(model, q_diag, r).K.reshape(4)
    return lqr_mod.design_discrete(model, period, q_diag, r).K.reshape(4)


@dataclasses.dataclass(slots=True)
class StepResult:
    """What one step produced: duty [-1, 1], voltage before clamping [V], and why if cut."""

    duty: float
    voltage: float
    cut_reason: str | None
    saturated: bool


def gain_problem(robot, K, control_period: float = DEFAULT_CONTROL_PERIOD) -> str | None:
    """Why the LQR gain ``K`` (V per m, m/s, rad, rad/s, ``u = -K x``) is dangerous, or None.

    It must stabilise the linear model, discrete at ``control_period``, both as the lockstep
    graph runs it (the command of sample k applied over period k) and with one period of
    delay (real time: the command arrives up to a period late): every closed-loop eigenvalue
    strictly inside the unit circle. The report's gain fails (its x sign, |pole| 1.016) and so
    does any gain far too large (the designed one x 1e6: |pole| 7.8e4).
    """
    ad, bd = linearized_model(robot).discretize(control_period)
    k = np.asarray(K, dtype=float).reshape(1, 4)
    nominal = float(np.max(np.abs(np.linalg.eigvals(ad - bd @ k))))
    # delayed: x_{k+1} = Ad x_k + Bd u_{k-1}, u_k = -K x_k  (state [x; u_{k-1}])
    delayed_a = np.block([[ad, bd], [-k, np.zeros((1, 1))]])
    delayed = float(np.max(np.abs(np.linalg.eigvals(delayed_a))))
    if nominal >= 1.0:
        return (f'the gain {k.ravel().tolist()} does not stabilise the model (largest closed-loop '
                f'|pole| {nominal:.4g} >= 1 at {control_period:g} s)')
    if delayed >= 1.0:
        return (f'the gain {k.ravel().tolist()} does not stabilise the model with one period of '
                f'command delay (largest |pole| {delayed:.4g} >= 1)')
    return None


class BalanceController:
    """The controller core (see the module docstring).

    Parameters
    ----------
    robot : RobotParams
        The robot; the LQR gain is computed from it (never pasted in).
    mode : {'lqr', 'pid'}
    limits : SafetyLimits
    pid_gains : dict or PidGains, optional
        Defaults: :data:`DEFAULT_PID`, output limit = the supply voltage.
    lqr_q_diag, lqr_r : LQR weights (defaults: the report's Q = I, R = 1).
    control_period : float
        The sample period the discrete LQR is designed for, s.
    blend_time : float
        Duration of the output blend after a mode switch, s.
    command_gate : float
        The observer's test of which command acted (:class:`bb_control.observer.StateObserver`),
        rad/s; ``math.inf``: off (the former observer).
    """

    def __init__(self, robot, mode: str = 'lqr', limits: SafetyLimits | None = None,
                 pid_gains=None, lqr_q_diag=DEFAULT_LQR_Q_DIAG, lqr_r=DEFAULT_LQR_R,
                 control_period: float = DEFAULT_CONTROL_PERIOD,
                 lqr_discrete: bool = DEFAULT_LQR_DISCRETE,
                 blend_time: float = DEFAULT_BLEND_TIME,
                 speed_source: str = DEFAULT_SPEED_SOURCE,
                 latency_compensation: bool = DEFAULT_LATENCY_COMPENSATION,
                 clock=None, command_gate: float = DEFAULT_COMMAND_GATE):
        if mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
        if speed_source not in SPEED_SOURCES:
            raise ValueError(f'speed_source must be one of {SPEED_SOURCES}, got {speed_source!r}')
        if not (math.isfinite(blend_time) and blend_time >= 0):
            raise ValueError(f'blend_time must be >= 0 s, got {blend_time!r}')
        self.robot = robot
        self.limits = limits or SafetyLimits()
        self.control_period = float(control_period)
        self.lqr_discrete = bool(lqr_discrete)
        self.blend_time = float(blend_time)
        self.speed_source = speed_source
        model = linearized_model(robot)
        self.observer = StateObserver(model, self.control_period, robot.wheel_radius,
                                      command_gate=command_gate)
        # latency: `clock()` [s] is the time now (the node's clock); None (the batch path,
        # lockstep) = every estimate is fresh when it steps
        self.clock = clock
        self.latency_compensation = bool(latency_compensation)
        self._history = CommandHistory()
        self._predictor = LatencyPredictor(*model.discretize(self.control_period),
                                           self.control_period)
        self.latency_periods = 0     # periods the last step carried its state forward
        self.latency_periods_max = 0  # the most since the start (or restart)
        self.speed_estimate = 0.0      # the travel speed the controllers used last, m/s
        self._lqr = None
        self.lqr_gain_given = False    # True: the LQR runs a gain given by set_lqr_gain()
        self.set_lqr_weights(lqr_q_diag, lqr_r)
        self._pid = None
        self.set_pid_gains(pid_gains)
        self.mode = mode
        self.armed = False
        self.fallen = False
        self.ready_since: float | None = None   # sample time it first became ready
        self.saturated = False
        self.cut_reason: str | None = 'not armed'
        self.last_cut_reason: str | None = 'not armed'
        self.last_voltage = 0.0      # the last voltage sent (clamped to the supply: applied)
        self._last_state = None      # [x, x_dot, theta, theta_dot] the last step used
        self.last_duty = 0.0
        self.last_t: float | None = None   # sample time of the newest estimate
        self.x_ref = 0.0
        self._blend_offset = 0.0
        self._blend_rate = 0.0
        self.counters = dict(steps=0, cuts=0, falls=0, rearms=0, switches=0, saturated=0,
                             predicted=0)

    # ---------------------------------------------------------------- configuration
    def set_lqr_weights(self, q_diag, r) -> None:
        """Recompute the LQR gain for new weights (ValueError if they are not valid).

        While a gain given by :meth:`set_lqr_gain` is in use, the weights are checked and
        stored, and the designed gain takes over at ``set_lqr_gain(None)``.
        """
        period = self.control_period if self.lqr_discrete else None
        K = lqr_gain(self.robot, q_diag, r, period)
        self._designed_K = K
        if not self.lqr_gain_given:
            self._lqr = lqr_mod.LqrController(K, self.robot.supply_voltage)
        self.lqr_q_diag = tuple(float(q) for q in q_diag)
        self.lqr_r = float(r)

    def set_lqr_gain(self, K=None) -> None:
        """Run the LQR with the gain ``K`` (4 finite numbers, V per m, m/s, rad, rad/s,
        ``u = -K x``), e.g. the report's ``[1.0, 0.1129, -37.7177, -1.4959]``; ``None`` or an
        empty sequence: back to the gain designed from the weights.

        ValueError (the running gain kept) unless ``K`` is 4 finite real numbers. A gain that
        does not stabilise the model is accepted (that is what one may want to try); see
        :meth:`lqr_gain_stable`.
        """
        if K is None or (not isinstance(K, (str, bytes)) and hasattr(K, '__len__')
                         and len(K) == 0):
            self.lqr_gain_given = False
            self._lqr = lqr_mod.LqrController(self._designed_K, self.robot.supply_voltage)
            return
        try:
            values = [v for v in K]
        except TypeError:
            raise ValueError(f'lqr gain must be a sequence of 4 numbers, got {K!r}') from None
        if len(values) != 4 or not all(
                not isinstance(v, bool) and isinstance(v, (int, float, np.integer, np.floating))
                and math.isfinite(float(v)) for v in values):
            raise ValueError(f'lqr gain must be 4 finite numbers (V per m, m/s, rad, rad/s), '
                             f'got {list(values)!r}')
        self._lqr = lqr_mod.LqrController([float(v) for v in values], self.robot.supply_voltage)
        self.lqr_gain_given = True

    def lqr_gain_stable(self) -> bool:
        """Whether the gain in use stabilises the linear model (discrete at the control
        period: all closed-loop eigenvalues inside the unit circle)."""
        return gain_problem(self.robot, self._lqr.K, self.control_period) is None

    @property
    def K(self) -> np.ndarray:
        """The LQR gain in use (V per m, m/s, rad, rad/s), ``u = -K x``."""
        return self._lqr.K.copy()

    def set_pid_gains(self, gains=None) -> None:
        """New PID gains (dict of PidGains fields or PidGains); the integral is kept, clamped."""
        if gains is None:
            gains = DEFAULT_PID
        if isinstance(gains, dict):
            values = dict(DEFAULT_PID)
            values.update(gains)
            values.setdefault('output_limit', self.robot.supply_voltage)
            gains = PidGains(**values)
        old = self._pid
        self._pid = TiltPid(gains)
        if old is not None:
            self._pid.x_ref = old.x_ref
            self._pid.integral = max(-gains.i_limit, min(gains.i_limit, old.integral))

    @property
    def pid(self) -> TiltPid:
        return self._pid

    def set_limits(self, limits: SafetyLimits) -> None:
        self.limits = limits

    # ---------------------------------------------------------------- mode
    def set_mode(self, mode: str, state=None) -> None:
        """Switch to ``mode`` bumplessly (ValueError for an unknown mode).

        ``state`` = the newest ``[x, x_dot, theta, theta_dot]`` (default: the state the last
        step used); the incoming controller is initialised so that its first output continues
        the outgoing one's last output.
        """
        if mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
        if mode == self.mode:
            return
        self.counters['switches'] += 1
        previous_output = self.last_voltage
        self.mode = mode
        if state is None:
            state = self._last_state
        if state is None or not self.armed:
            self._reset_controllers(self.x_ref)
            return
        state = [float(v) for v in state]
        rel = [state[0] - self.x_ref, state[1], state[2], state[3]]
        if mode == 'pid':
            self._pid.x_ref = self.x_ref
            residual = self._pid.initialize_from_output(previous_output, state)
            self._start_blend(residual)
        else:
            self._start_blend(previous_output - self._lqr.voltage(rel))

    def _start_blend(self, offset: float) -> None:
        if self.blend_time <= 0:          # no blend: the incoming controller takes over at once
            self._blend_offset = self._blend_rate = 0.0
            return
        self._blend_offset = float(offset)
        self._blend_rate = abs(offset) / self.blend_time

    def _reset_controllers(self, x_ref: float = 0.0) -> None:
        self.x_ref = float(x_ref)
        self._pid.reset(x_ref)
        self.observer.reset()
        self._blend_offset = 0.0
        self._blend_rate = 0.0

    def restart(self) -> None:
        """Back to the state at construction (a sim reset): not armed, no estimate yet."""
        self.armed = False
        self.fallen = False
        self.ready_since = None
        self.saturated = False
        self.cut_reason = 'not armed'
        self.last_voltage = 0.0
        self.last_duty = 0.0
        self.last_t = None
        self._last_state = None
        self._history.clear()
        self.latency_periods = self.latency_periods_max = 0
        self._reset_controllers(0.0)

    # ---------------------------------------------------------------- stepping
    def _cut(self, reason: str) -> StepResult:
        if reason in INPUT_CUTS and not self.armed:
            self.ready_since = None      # not ready any more: arm_delay starts again when it is
        if self.cut_reason != reason:
            self.counters['cuts'] += 1
        self.cut_reason = reason
        self.last_cut_reason = reason
        self.saturated = False
        self.last_voltage = 0.0
        self.last_duty = 0.0
        self._sent(0.0)
        self._reset_controllers(self.x_ref)
        return StepResult(0.0, 0.0, reason, False)

    def _now(self) -> float | None:
        return self.clock() if self.clock is not None and self.latency_compensation else None

    def _sent(self, voltage: float) -> None:
        now = self._now()
        if now is not None:
            self._history.add(now, voltage)

    def check_timeout(self, now: float) -> str | None:
        """The reason the motors must be off at time ``now`` [s] for lack of input, or None.

        ``'no estimate'`` before the first estimate, ``'stale estimate'`` when the newest one is
        older than ``input_timeout``. When not None the caller publishes 0 (:meth:`cut`).
        """
        if self.last_t is None:
            return 'no estimate'
        if now - self.last_t > self.limits.input_timeout + 1e-9:   # 1 ns: float stamps
            return 'stale estimate'
        return None

    @property
    def ready(self) -> bool:
        """Ready to balance: the last step had fresh, finite inputs and the body has not fallen.

        The sim holds the body until the controller is ready (and the estimator), so that the
        robot is released only to a controller that can catch it. Not armed yet (tilted beyond
        ``rearm_angle``, or before ``arm_time``) still counts as ready: it is the controller's
        own rule, and the release must not wait for it.
        """
        return (self.last_t is not None and not self.fallen
                and self.cut_reason not in INPUT_CUTS)

    def cut(self, reason: str) -> StepResult:
        """Motors off for ``reason`` (controllers reset)."""
        return self._cut(reason)

    def _controlled_state(self, x, x_dot, theta, theta_dot, t, t_prev, dt) -> tuple:
        """The state the controllers act on: the observer's (``speed_source`` observer), carried
        forward by the estimate's age (see the module docstring)."""
        now = self._now()
        lag = 0 if now is None else \
            self._predictor.periods(t, now, self.limits.input_timeout)    # 0: lockstep
        if self.speed_source == 'observer':
            # the voltage applied since the last sample is the last one sent (0 after a cut)
            steps = max(1, int(round(dt / self.control_period))) if dt > 0 else 1
            u_prev = self.last_voltage
            if lag and t_prev is not None:
                u_prev = self._history.in_effect(t_prev)     # sent late: what acted then
            # the observer's travel, speed and tilt replace the differenced encoder speed and
            # the estimator's tilt; the rate stays the estimator's (measured on the batch
            # path: the observer's rate, or the rate minus the observed offset, give a larger
            # steady tilt RMS, 0.31-0.37 deg instead of 0.22 deg for lqr+kalman)
            x, x_dot, theta, _ = self.observer.estimate(u_prev, x, theta, theta_dot, steps,
                                                        x_dot)
        self.latency_periods = lag
        if lag:
            # the command acts `lag` periods after the sample: control the state of then
            x, x_dot, theta, theta_dot = self._predictor.predict(
                [x, x_dot, theta, theta_dot], t, lag, self._history)
            self.counters['predicted'] += 1
            self.latency_periods_max = max(self.latency_periods_max, lag)
        return x, x_dot, theta, theta_dot

    def step(self, theta: float, theta_dot: float, phi: float, phi_dot: float,
             t: float) -> StepResult:
        """One control step for the estimate of sample time ``t`` [s] (see module docstring)."""
        self.counters['steps'] += 1
        if not (isinstance(theta, _REAL) and isinstance(theta_dot, _REAL)
                and isinstance(phi, _REAL) and isinstance(phi_dot, _REAL)
                and isinstance(t, _REAL) and _isfinite(theta) and _isfinite(theta_dot)
                and _isfinite(phi) and _isfinite(phi_dot) and _isfinite(t)):
            return self._cut('non-finite input')
        t_prev = self.last_t
        dt = 0.0 if t_prev is None else t - t_prev
        if dt < 0:
            dt = 0.0
        self.last_t = t
        r = self.robot.wheel_radius
        x = r * (phi + theta)                     # ground travel of the axle
        x_dot = r * (phi_dot + theta_dot)
        lim = self.limits
        if abs(theta) > lim.fall_angle:
            if not self.fallen:
                self.counters['falls'] += 1
            self.fallen = True
            self.armed = False
            return self._cut('fallen')
        if not self.armed:
            if t < lim.arm_time - 1e-9:           # 1 ns: float stamps
                return self._cut('waiting for arm_time')
            if self.ready_since is None:
                self.ready_since = t
            if not self.fallen and t < self.ready_since + lim.arm_delay - 1e-9:
                return self._cut('waiting for arm_delay')
            if abs(theta) <= lim.rearm_angle:
                self.armed = True
                if self.fallen:
                    self.counters['rearms'] += 1
                self.fallen = False
                self._reset_controllers(x)        # hold the position where it re-armed
                dt = 0.0
            else:
                return self._cut('fallen' if self.fallen else 'not armed')
        self.cut_reason = None
        x, x_dot, theta, theta_dot = self._controlled_state(x, x_dot, theta, theta_dot, t,
                                                            t_prev, dt)
        self.speed_estimate = x_dot
        self._last_state = [x, x_dot, theta, theta_dot]
        if self.mode == 'lqr':
            u = self._lqr.voltage([x - self.x_ref, x_dot, theta, theta_dot])
        else:
            u = self._pid.update(theta, theta_dot, dt, x, x_dot)
        if self._blend_offset != 0.0:
            u += self._blend_offset
            step = self._blend_rate * dt
            if abs(self._blend_offset) <= step:
                self._blend_offset = 0.0
            else:
                self._blend_offset -= math.copysign(step, self._blend_offset)
        vmax = self.robot.supply_voltage
        self.saturated = abs(u) > vmax
        if self.saturated:
            self.counters['saturated'] += 1
        self.last_voltage = max(-vmax, min(vmax, u))
        self.last_duty = lqr_mod.voltage_to_duty(u, vmax)
        self._sent(self.last_voltage)
        return StepResult(self.last_duty, u, None, self.saturated)

    def status(self) -> dict:
        """Observable state: mode, armed, fallen, saturated, cut reasons, gains, counters."""
        return dict(mode=self.mode, armed=self.armed, fallen=self.fallen,
                    ready_since=self.ready_since,
                    saturated=self.saturated, motors_cut=self.cut_reason is not None,
                    cut_reason=self.cut_reason, last_cut_reason=self.last_cut_reason,
                    duty=self.last_duty, speed_source=self.speed_source,
                    speed_estimate=self.speed_estimate, lqr_gain=[float(k) for k in self._lqr.K],
                    lqr_gain_given=self.lqr_gain_given,
                    estimate_offsets=list(self.observer.offsets),
                    latency_compensation=self.latency_compensation,
                    latency_periods=self.latency_periods,
                    latency_periods_max=self.latency_periods_max,
                    pid_integral=self._pid.integral,
                    counters=dict(self.counters, **self.observer.counters))
