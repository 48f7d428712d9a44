"""State observer: the robot's state from the encoder angle, the applied voltage and the model,
with the tilt estimator's output used only for what it gets right.

Pure numpy/scipy. Why (measured on the batch path, docs/control.md):

- the encoders give the wheel angle in ticks of 11 mrad and a speed differenced over 10 samples
  (50 ms): fed straight into the LQR's large speed gain (about -44 V/(m/s), mostly the
  back-EMF compensation) that delayed, quantised speed makes the duty chatter between the
  limits;
- the tilt estimator (the report's Kalman filter, accelerometer at the height of the centre of
  mass) is wrong by several degrees for seconds after the release: the accelerometer sees the
  robot's acceleration, the filter moves its gyro-bias estimate, and both its tilt and its
  bias-corrected rate then carry a slowly decaying offset (0.1-0.3 rad/s on the rate, 3 deg
  on the tilt). An observer that trusts that tilt and rate (the first design here) let the
  robot lean on the offset and run away.

So the observer estimates, besides ``[x, x_dot, theta, theta_dot]``, the two offsets of the
estimator's output: ``e_th`` (tilt) and ``e_r`` (rate), with ``e_th' = e_r`` (the estimator's
tilt integrates its own rate) and both random walks. Measurements::

    y1 = r phi               = x - r theta            (encoder angle: exact up to a tick)
    y2 = theta_estimate      = theta + e_th
    y3 = rate_estimate       = theta_dot + e_r

The absolute tilt is then fixed by the model (gravity: a robot that leans must accelerate to
stay up, which the encoders see and the voltage explains), the estimator's output supplies
the fast, relative part.

Which command acted (:meth:`StateObserver.estimate`, ``command_gate``): the observer predicts
each period with the newest command the controller sent, but live a command reaches the motors
some time later, and when the command's path stalls (measured live: the sim received nothing
for 60 ms while the controller sent 12 commands) none of the commands sent meanwhile acts.
Trusting them, the observer and the LQR form a loop of their own that does not go through the
plant: with the plant still, the observer's speed and tilt run away by x1.7 per period and the
duty reaches its bound in 7 periods; when the stalled commands arrive, the full-scale duty
kicks the robot into a saturated 9 Hz oscillation with the wheels skidding. So the measured
rate decides: when the prediction with the newest command ``u`` misses it by more than
``command_gate`` (0.1 rad/s: :data:`DEFAULT_COMMAND_GATE`) and the voltage ``v``
last taken as acting explains it better, ``v`` acted the share ``a`` in [0, 1] of the period
before ``u`` (the model's two zero-order holds, :func:`_share_effects`; ``a`` from the rate),
and ``v`` stays the acting voltage while ``a = 1`` (nothing arrived). Within the gate the newest
command is taken as acting, as before (the lockstep default runs are unchanged to the bit; a
push leaves the gate). The test starts
:data:`SETTLE_PERIODS` after a (re)start, when the observer's innovations are those of the
steady state. An old voltage is taken as acting for at most :data:`MAX_NOT_ACTING` periods in
a row (0.2 s, longer than any real stall), after which the test settles again: unbounded, an
observer whose miss stayed beyond the gate for another reason (a skid, the release's
saturated transient, its own error) kept an old voltage as acting period after period while
its offsets ran away (measured live: 150 periods, 0.65 rad and 3.4 rad/s, and the robot fell
slowly; on the nonlinear model, 3 V the model does not know for 50 ms: 68 periods and a fall,
bounded 11.1 deg at most).
Discrete model at the sample period ``T`` (zero-order hold):
``xi[k+1] = Ad xi[k] + Bd u[k]``; process noise: a voltage disturbance ``sigma_u`` [V], white
accelerations ``sigma_acc`` on ``x_dd`` and ``theta_dd``, offset random walks ``sigma_rate_drift``
[(rad/s)/sqrt(s)] and ``sigma_tilt_drift`` [rad/sqrt(s)]. Steady-state Kalman gain.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from bb_description.linear_model import LinearModel

N_STATES = 6   # x, x_dot, theta, theta_dot, e_th (tilt offset), e_r (rate offset)
DEFAULT_COMMAND_GATE = 0.1
"""rad/s: the rate innovation beyond which the observer tests whether the newest command acted.
Measured on the batch path (20 s, LQR, either estimator): the innovation's largest is 0.019
rad/s in lockstep and 0.05 rad/s with the commands acting 3-4 ms late in the period as live;
while the command path stalls it reaches 2.6 rad/s (a volt not acting misses by 0.3 rad/s)."""
SETTLE_PERIODS = 20
"""Periods after a (re)start before the observer tests which command acted (0.1 s at 200 Hz;
in lockstep the first period after the arming misses the rate by 0.4 rad/s)."""


MAX_NOT_ACTING = 40
"""Periods in a row, at most, that the observer takes an older voltage as still acting (0.2 s at
200 Hz); after them the newest command is taken as acting and the test waits
:data:`SETTLE_PERIODS` again. Measured on the batch path: a command that really did not act
(the PID on the report's dead zone and gear play, seed 1) did so for 21 periods at most, the
stalls of the command path measured live lasted up to 23, and the sim's command timeout is 20
(a stall beyond it leaves the motors off, not on the old voltage); the lock-ins below lasted
68 (batch) and 150 (live) periods."""


SHARE_STEPS = 50
"""Steps of the table of the effect of a command acting late in the period (share 0 to 1)."""


def _share_effects(model: LinearModel, period: float):
    """``(shares, W, C3 W)``: for the old voltage acting the share ``a`` of the period before
    the new one, the state's difference from the prediction with the new one alone is
    ``W(a) (v_old - v_new)``, ``W(a) = e^{A (1 - a) T} int_0^{a T} e^{A s} B ds`` (the model's
    zero-order holds of the two parts); ``W(1) = Bd``. Tabulated at :data:`SHARE_STEPS` + 1
    shares, for the six states (the offsets get none)."""
    A = np.asarray(model.A, dtype=float)
    B = np.asarray(model.B, dtype=float).reshape(4, 1)
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = A, B

    def zoh(h):
        m = scipy.linalg.expm(aug * h)
        return m[:n, :n], m[:n, n]

    shares = np.linspace(0.0, 1.0, SHARE_STEPS + 1)
    effects = np.zeros((len(shares), N_STATES))
    for i, a in enumerate(shares):
        _, b_old = zoh(a * period)               # the old voltage's part ...
        a_new, _ = zoh((1.0 - a) * period)       # ... carried over the new one's
        effects[i, :n] = a_new @ b_old
    rate = effects[:, 3].copy()                  # C3 W: the rate row (theta_dot + e_r)
    if not np.all(np.diff(rate / rate[-1]) > 0):
        raise ValueError('the model\'s rate response to a late command is not monotonic')
    return shares, effects, rate


def measurement_matrix(wheel_radius: float) -> np.ndarray:
    """``C`` of ``y = [r phi, theta_estimate, rate_estimate] = C [x, x_dot, theta, theta_dot,
    e_th, e_r]``."""
    r = float(wheel_radius)
    return np.array([[1.0, 0.0, -r, 0.0, 0.0, 0.0],
                     [0.0, 0.0, 1.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0, 0.0, 1.0]])


class StateObserver:
    """Steady-state Kalman filter for ``[x, x_dot, theta, theta_dot]`` plus the estimator's
    offsets (see the module docstring).

    Parameters
    ----------
    model : LinearModel
    period : float
        Sample period [s] the gain is designed for.
    wheel_radius : float
        r [m] (``y1 = r phi``).
    sigma_u : float
        Std of the input disturbance [V].
    sigma_acc : float
        Std of the white accelerations [m/s^2, rad/s^2] (times the period per sample).
    sigma_phi, sigma_theta, sigma_rate : float
        Measurement noise std of ``r phi`` [m], the estimated tilt [rad] and rate [rad/s].
    sigma_rate_drift, sigma_tilt_drift : float
        Random-walk intensities of the rate offset [(rad/s)/sqrt(s)] and tilt offset
        [rad/sqrt(s)].
    command_gate : float
        Rate innovation [rad/s] beyond which the newest command is not taken as acting unless
        it explains the measured rate (module docstring); ``math.inf``: always taken (the
        former observer).
    """

    def __init__(self, model: LinearModel, period: float, wheel_radius: float,
                 sigma_u: float = 0.5, sigma_acc: float = 0.05, sigma_phi: float = 4.5e-4,
                 sigma_theta: float = 0.01, sigma_rate: float = 0.02,
                 sigma_rate_drift: float = 0.3, sigma_tilt_drift: float = 0.03,
                 command_gate: float = DEFAULT_COMMAND_GATE):
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f'observer period must be > 0 s, got {period!r}')
        if not (math.isfinite(wheel_radius) and wheel_radius > 0):
            raise ValueError(f'observer wheel_radius must be > 0 m, got {wheel_radius!r}')
        for name, v in (('sigma_u', sigma_u), ('sigma_acc', sigma_acc),
                        ('sigma_phi', sigma_phi), ('sigma_theta', sigma_theta),
                        ('sigma_rate', sigma_rate), ('sigma_rate_drift', sigma_rate_drift),
                        ('sigma_tilt_drift', sigma_tilt_drift)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'observer {name} must be > 0, got {v!r}')
        if not (isinstance(command_gate, (int, float)) and command_gate > 0):
            raise ValueError(f'observer command_gate must be > 0 rad/s (inf: off), got '
                             f'{command_gate!r}')
        self.model = model
        self.period = float(period)
        self.wheel_radius = float(wheel_radius)
        ad, bd = model.discretize(period)
        self.Ad = np.eye(N_STATES)
        self.Ad[:4, :4] = ad
        self.Ad[4, 5] = period                    # e_th' = e_r
        self.Bd = np.zeros((N_STATES, 1))
        self.Bd[:4] = bd
        self._bd = self.Bd[:, 0]                  # Bd as a vector (a view)
        self.C = measurement_matrix(wheel_radius)
        G = np.zeros((N_STATES, 4))
        G[1, 0] = G[3, 1] = period                # white accelerations on x_dd and theta_dd
        G[5, 2] = G[4, 3] = math.sqrt(period)     # random walks of the offsets
        Qn = (self.Bd @ self.Bd.T) * sigma_u ** 2 + G @ np.diag(
            [sigma_acc ** 2, sigma_acc ** 2, sigma_rate_drift ** 2, sigma_tilt_drift ** 2]) @ G.T
        Rn = np.diag([sigma_phi ** 2, sigma_theta ** 2, sigma_rate ** 2])
        # prior covariance P: P = Ad P Ad' - Ad P C'(C P C' + Rn)^-1 C P Ad' + Qn
        P = scipy.linalg.solve_discrete_are(self.Ad.T, self.C.T, Qn, Rn)
        self.L = P @ self.C.T @ np.linalg.inv(self.C @ P @ self.C.T + Rn)
        # the rate innovation beyond which the newest command is tested
        self.command_gate = float(command_gate)
        self.rate_gate = self.command_gate
        self._share_effect = _share_effects(model, self.period)
        self.xhat = np.zeros(N_STATES)
        self.initialized = False
        self.acting = 0.0               # V: the voltage taken as acting at the last sample
        self.share = 0.0                # the last period's share the old voltage acted
        self._periods = 0               # periods since the (re)start
        self._not_acting = 0            # periods in a row the old voltage was taken as acting
        self.counters = {'commands_not_acting': 0, 'commands_late': 0,
                         'not_acting_limit': 0}

    def reset(self, state=None) -> None:
        """Start again (at ``state`` = ``[x, x_dot, theta, theta_dot]`` if given, offsets 0;
        else at the next measurement)."""
        self.xhat = np.zeros(N_STATES)
        self.acting = 0.0
        self._periods = 0
        self._not_acting = 0
        if state is None:
            self.initialized = False
        else:
            self.xhat[:4] = np.asarray(state, dtype=float).reshape(4)
            self.initialized = True

    @property
    def offsets(self) -> tuple[float, float]:
        """The estimated offsets of the tilt estimator's output: (tilt [rad], rate [rad/s])."""
        return float(self.xhat[4]), float(self.xhat[5])

    def update(self, u_applied: float, y, steps: int = 1, x_dot_init: float = 0.0) -> np.ndarray:
        """Predict ``steps`` periods with the voltage applied since the last call, correct with
        ``y = [x, theta, theta_dot]`` (m, rad, rad/s; ``x = r (phi + theta)`` as the controller
        forms it, so ``r phi = x - r theta``). The first call after a reset starts from ``y``
        with the speed ``x_dot_init`` [m/s] and zero offsets. Returns the estimate of
        ``[x, x_dot, theta, theta_dot]`` (a copy).
        """
        x, theta, rate = (float(v) for v in np.asarray(y, dtype=float).reshape(3))
        return np.array(self.estimate(u_applied, x, theta, rate, steps, x_dot_init))

    def estimate(self, u_applied: float, x: float, theta: float, rate: float, steps: int = 1,
                 x_dot_init: float = 0.0) -> list:
        """:meth:`update` with ``y`` as three numbers and the estimate as a list of 4 floats
        (the controller's per-sample call)."""
        x, theta, rate = float(x), float(theta), float(rate)
        u_applied = float(u_applied)
        if not self.initialized:
            self.xhat = np.array([x, float(x_dot_init), theta, rate, 0.0, 0.0])
            self.initialized = True
            self.acting = u_applied
            self._periods = 0
            return self.xhat[:4].tolist()
        meas = np.array([x - self.wheel_radius * theta, theta, rate])
        bu = self._bd * u_applied
        # ndarray.dot: the products of @ and np.dot (the same BLAS call), without the
        # dispatch of the np.dot function
        ad = self.Ad
        prior = ad.dot(self.xhat) + bu                                     # x- = Ad x + Bd u
        steps = int(steps)
        for _ in range(1, steps):                                          # at least one period
            prior = ad.dot(prior) + bu
        acting = u_applied
        share = 0.0
        dv = self.acting - u_applied
        self._periods += steps
        if steps == 1 and dv != 0.0 and self._periods > SETTLE_PERIODS:
            nu = rate - prior[3] - prior[5]                                # y3 - C3 x-
            if abs(nu) > self.rate_gate:
                # did the newest command act? the share a of the period the old voltage v
                # acted before the new one u: x(a) = x- + W(a) (v - u), with the rate's
                # C3 W(a) (v - u) = nu (its value at a, in [0, 1])
                shares, effects, rate_effect = self._share_effect
                ratio = nu / (rate_effect[-1] * dv)          # C3 W(a) / C3 W(1)
                if ratio > 0.0:
                    a = share = float(np.interp(ratio, rate_effect / rate_effect[-1], shares))
                    i = min(int(a * (len(shares) - 1)), len(shares) - 2)
                    f = a * (len(shares) - 1) - i
                    prior = prior + ((1.0 - f) * effects[i] + f * effects[i + 1]) * dv
                    if a >= 1.0:
                        acting = self.acting          # nothing arrived: the old one still acts
                        self.counters['commands_not_acting'] += 1
                    else:
                        self.counters['commands_late'] += 1
        self._not_acting = self._not_acting + 1 if acting != u_applied else 0
        if self._not_acting >= MAX_NOT_ACTING:
            # longer than a real stall: from the next period on the newest acts, and
            # the test waits until the innovations settle again
            self._not_acting = 0
            self._periods = 0
            self.counters['not_acting_limit'] += 1
        self.acting = acting
        self.share = share
        self.xhat = prior + self.L.dot(meas - self.C.dot(prior))           # x = x- + L (y - C x-)
        return self.xhat.tolist()[:4]
