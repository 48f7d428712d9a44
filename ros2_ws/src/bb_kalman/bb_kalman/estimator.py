"""What every tilt estimator of bb_kalman shares (no rclpy).

- :class:`TiltEstimator`: the interface of a 1-axis tilt filter (the report's Kalman filter,
  the complementary filter) plus the report's start-up sequence (section 3.4.5): the first
  ``init_samples`` samples are taken with the sensor held still; the gyro bias starts as their
  mean rate and the angle as the accelerometer pitch of their mean specific force. Nothing is
  estimated before that: :meth:`TiltEstimator.update` returns ``False`` until it is done.
- :class:`EstimatorRunner`: what stands between raw IMU samples and a filter: input check
  (non-finite, saturated), ``dt`` from the stamps, dropped and stale samples, re-initialisation
  after a gap or a jump back in time, counters. The ROS node only translates messages.

Units: SI, radians. Tilt ``theta`` is pitch about +y, positive when the top leans forward.
"""

from __future__ import annotations

import math

from bb_kalman.accel_angle import (
    DEFAULT_ACCEL_RANGE_G, DEFAULT_GYRO_RANGE_DPS, accel_limit, accel_pitch, check_sample,
    gyro_limit)

DEFAULT_INIT_SAMPLES = 50
"""Stationary samples averaged at start-up (the report's ``zero_calculation()``: 50 samples)."""

DEFAULT_INIT_MAX_RATE_STD = 0.05
"""rad/s (2.9 deg/s): a start-up whose gyro rates spread more than this was not stationary.

The MPU-6050's rate noise at 200 Hz is about 1e-3 rad/s; a robot that starts falling, or is
moved, during the start-up spreads its rates far beyond the limit, and its mean rate would be
a wrong bias. Such a start-up is discarded and begun again.
"""

DEFAULT_MAX_GAP = 0.1
"""s (20 periods at the report's 200 Hz): a longer stamp gap is a gap in the data. After the
start-up the filter coasts over it (one step of at most ``max_gap``: its covariance grows, the
gyro rate is not extrapolated further); during the start-up it restarts the start-up."""

DEFAULT_STAMP_TOLERANCE = 0.1
"""s: a sample whose stamp advanced by more than this more than the receiver's clock did since
the last accepted sample claims the future: not believed, dropped and counted (a stamp is a
claim). A late sample (the clock advanced more) is data delivered late and is taken."""

BAD_STAMP_RESYNC = 3
"""Consecutive unbelieved stamps after which the stamps are believed again (the clock moved)."""

DEFAULT_INIT_MAX_TILT = 0.785
"""rad (45 deg, the controller's fall angle): a start-up on a body tilted more waits."""

BACKWARD_RUN_REINIT = 3
"""Consecutive stamps older than the last accepted one that count as a time jump back."""


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (value > 0.0 and math.isfinite(value)):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return value


def check_init_samples(n) -> int:
    """Validate the number of start-up samples (an int >= 1)."""
    if isinstance(n, bool) or int(n) != n or int(n) < 1:
        raise ValueError(f'init_samples must be an integer >= 1, got {n!r}')
    return int(n)


class StationaryStats:
    """Statistics of the start-up samples: means and sample variances (report eqs. 29-30)."""

    __slots__ = ('n', 'theta_acc', 'bias', 'theta_acc_var', 'rate_var')

    def __init__(self, n, theta_acc, bias, theta_acc_var, rate_var):
        self.n = n                          # number of samples
        self.theta_acc = theta_acc          # accelerometer pitch of the mean specific force [rad]
        self.bias = bias                    # mean gyro rate [rad/s]
        self.theta_acc_var = theta_acc_var  # variance of the per-sample accel. pitch [rad^2]
        self.rate_var = rate_var            # variance of the gyro rate [(rad/s)^2]

    def __repr__(self):
        return (f'StationaryStats(n={self.n}, theta_acc={self.theta_acc:.6g}, '
                f'bias={self.bias:.6g}, '
                f'theta_acc_var={self.theta_acc_var:.3g}, rate_var={self.rate_var:.3g})')


class TiltEstimator:
    """Base class: a 1-axis tilt filter with the report's stationary start-up.

    Subclasses implement :meth:`initialise` (set the state), :meth:`step` (one filter step from a
    gyro rate, an accelerometer angle and dt) and the read-outs :attr:`angle`, :attr:`bias`,
    :attr:`angle_variance`, :attr:`bias_variance`.

    Parameters
    ----------
    init_samples : int
        Number of stationary samples averaged before the first estimate (>= 1).
    init_max_rate_std : float
        rad/s; if the standard deviation of the start-up gyro rates exceeds it, the sensor
        moved: the start-up is discarded and begins again (counted in :attr:`init_restarts`).

    A start-up whose mean accelerometer pitch is beyond :attr:`init_max_tilt` (the body lies
    on the ground) is discarded too: a filter never starts on a fallen body. :attr:`waiting`
    says why the start-up last began again (None while it has not).
    """

    def __init__(self, init_samples: int = DEFAULT_INIT_SAMPLES,
                 init_max_rate_std: float = DEFAULT_INIT_MAX_RATE_STD):
        self._init_samples = check_init_samples(init_samples)
        self.init_max_rate_std = _positive('init_max_rate_std', init_max_rate_std)
        self.init_restarts = 0
        self.init_max_tilt = DEFAULT_INIT_MAX_TILT
        self.waiting: str | None = None
        self.stats: StationaryStats | None = None
        self.reset()

    # -- start-up ---------------------------------------------------------------------------
    @property
    def init_samples(self) -> int:
        return self._init_samples

    @init_samples.setter
    def init_samples(self, n: int) -> None:
        """Takes effect at the next start-up (a running filter is not disturbed)."""
        self._init_samples = check_init_samples(n)

    @property
    def initialised(self) -> bool:
        """True once the start-up is over (estimates are valid)."""
        return self._initialised

    @property
    def init_count(self) -> int:
        """Start-up samples collected so far."""
        return self._n

    def reset(self) -> None:
        """Forget everything: the next ``init_samples`` samples start the filter again."""
        self._initialised = False
        self._n = 0
        self._sum_rate = self._sum_rate2 = 0.0
        self._sum_ax = self._sum_az = 0.0
        self._sum_th = self._sum_th2 = 0.0

    def update(self, rate: float, ax: float, az: float, dt: float) -> bool:
        """Feed one IMU sample; return True if an estimate is available for it.

        Parameters
        ----------
        rate : float
            Gyro rate about +y [rad/s] (bias included).
        ax, az : float
            Specific force along x and z [m/s^2] (any common unit: only the direction is used).
        dt : float
            Time since the previous sample [s], > 0. Ignored during the start-up.
        """
        if not (math.isfinite(rate) and math.isfinite(ax) and math.isfinite(az)):
            raise ValueError(f'non-finite sample: rate={rate!r}, ax={ax!r}, az={az!r}')
        if self._initialised:
            if not (dt > 0.0 and dt < math.inf):
                raise ValueError(f'dt must be finite and > 0, got {dt!r}')
            self.step_sample(rate, ax, az, dt)
            return True
        th = accel_pitch(ax, az)
        self._n += 1
        self._sum_rate += rate
        self._sum_rate2 += rate * rate
        self._sum_ax += ax
        self._sum_az += az
        self._sum_th += th
        self._sum_th2 += th * th
        if self._n < self._init_samples:
            return False
        n = self._n
        mean_rate = self._sum_rate / n
        mean_th = self._sum_th / n
        # eq. 29: unbiased sample variance (0 for a single sample)
        var_rate = (max(self._sum_rate2 - n * mean_rate * mean_rate, 0.0) / (n - 1)
                    if n > 1 else 0.0)
        var_th = max(self._sum_th2 - n * mean_th * mean_th, 0.0) / (n - 1) if n > 1 else 0.0
        theta0 = accel_pitch(self._sum_ax / n, self._sum_az / n)
        if var_rate > self.init_max_rate_std ** 2:      # moved during the start-up: again
            self.waiting = (f'body moving (gyro std {math.sqrt(var_rate):.3f} rad/s > '
                            f'{self.init_max_rate_std:g})')
        elif abs(theta0) > self.init_max_tilt:          # lying on the ground: again
            self.waiting = (f'body lying at {math.degrees(theta0):.0f} deg (beyond '
                            f'{math.degrees(self.init_max_tilt):.0f} deg)')
        else:
            self.waiting = None
        if self.waiting is not None:
            self.init_restarts += 1
            self.reset()
            return False
        self.stats = StationaryStats(n, theta0, mean_rate, var_th, var_rate)
        self.start(self.stats)
        self._initialised = True
        return True

    def start(self, stats: StationaryStats) -> None:
        """End of start-up: angle from the accelerometer, bias = mean gyro rate."""
        self.initialise(stats.theta_acc, stats.bias)

    def initialise(self, theta: float, bias: float) -> None:
        """Set the state directly and mark the filter started (subclasses set ``_initialised``)."""
        raise NotImplementedError

    # -- filter -----------------------------------------------------------------------------
    def step_sample(self, rate: float, ax: float, az: float, dt: float) -> None:
        """One filter step from a raw sample; the 1-axis filters use the accelerometer pitch.

        A filter that models the specific force itself (``model_kalman``) overrides this.
        """
        self.step(rate, math.atan2(-ax, az), dt)

    def step(self, rate: float, theta_acc: float, dt: float) -> None:
        """One filter step from a gyro rate [rad/s], an accelerometer angle [rad] and dt [s]."""
        raise NotImplementedError

    @property
    def angle(self) -> float:
        """Estimated tilt [rad]."""
        raise NotImplementedError

    @property
    def bias(self) -> float:
        """Estimated gyro bias about +y [rad/s]."""
        raise NotImplementedError

    @property
    def angle_variance(self) -> float:
        """Variance of the tilt estimate [rad^2]."""
        raise NotImplementedError

    @property
    def bias_variance(self) -> float:
        """Variance of the bias estimate [(rad/s)^2]."""
        raise NotImplementedError


# Events of EstimatorRunner.process (``runner.last_event``)
EV_OUTPUT = 'output'            # an estimate for this sample
EV_INIT = 'initialising'        # taken as a start-up sample, no estimate yet
EV_NONFINITE = 'nonfinite'      # dropped: NaN / inf value
EV_SATURATED = 'saturated'      # dropped: an axis at full scale
EV_FREEFALL = 'freefall'        # dropped: specific force ~0 (free fall, a frame of zeros)
EV_STALE = 'stale_stamp'        # dropped: stamp not newer than the last accepted one
EV_BAD_STAMP = 'bad_stamp'      # dropped: stamp disagrees with the receiver's clock
EV_GAP = 'gap'                  # stamp gap > max_gap after the start-up: coasted over it
EV_REINIT_GAP = 'reinit_gap'    # stamp gap > max_gap during the start-up: start-up restarted
EV_REINIT_BACK = 'reinit_back'  # time jumped back (clock too: a replay loop): re-initialised

COUNTER_NAMES = ('received', 'estimated', 'dropped_nonfinite', 'dropped_saturated',
                 'dropped_freefall',
                 'dropped_stale_stamp', 'dropped_bad_stamp', 'gaps', 'reinit_gap',
                 'reinit_back')


class EstimatorRunner:
    """Raw IMU samples in, filter estimates out; bad input never reaches the filter.

    Parameters
    ----------
    estimator : TiltEstimator
        The filter (Kalman or complementary).
    accel_range_g, gyro_range_dps : float
        Sensor full scale; an axis at (99.9 % of) it is saturated and the sample dropped.
    max_gap : float
        s; a stamp more than ``max_gap`` after the last accepted one is a gap: after the
        start-up the filter coasts over it (counted in ``gaps``; never a re-initialisation),
        during the start-up the start-up begins again. A stamp more than ``max_gap`` before it
        re-initialises (time jumped back). A stamp equal to the last one, or slightly older
        (out-of-order delivery), is dropped; :data:`BACKWARD_RUN_REINIT` such older stamps in a
        row count as a jump back.
    stamp_tolerance : float
        s; with the receiver's clock given to :meth:`process` (``now_ns``), a stamp that
        advanced more than this beyond the clock since the last accepted sample (0.2 s or 100 s
        ahead) is dropped and counted, unless :data:`BAD_STAMP_RESYNC` in a row do. A stamp
        older than the last accepted one while the clock did not go back (1 s old, or 0) is
        dropped as stale; only with the clock (or, without one, by more than ``max_gap`` or
        :data:`BACKWARD_RUN_REINIT` times in a row) does time jumping back re-initialise.

    The gyro x and z axes have no filter: their bias is the mean of the start-up samples, and
    :attr:`rate_x` / :attr:`rate_z` are corrected with it (:attr:`rate_y` with the filter's bias).
    """

    def __init__(self, estimator: TiltEstimator, accel_range_g: float = DEFAULT_ACCEL_RANGE_G,
                 gyro_range_dps: float = DEFAULT_GYRO_RANGE_DPS, max_gap: float = DEFAULT_MAX_GAP,
                 stamp_tolerance: float = DEFAULT_STAMP_TOLERANCE):
        self.estimator = estimator
        self._accel_lim = accel_limit(_positive('accel_range_g', accel_range_g))
        self._gyro_lim = gyro_limit(_positive('gyro_range_dps', gyro_range_dps))
        self.max_gap = max_gap
        self.stamp_tolerance = stamp_tolerance
        self.counters = dict.fromkeys(COUNTER_NAMES, 0)
        self.last_event = None
        self.rate_x = self.rate_y = self.rate_z = 0.0
        self._restart()

    @property
    def max_gap(self) -> float:
        return self._max_gap_ns * 1e-9

    @max_gap.setter
    def max_gap(self, value: float) -> None:
        self._max_gap_ns = int(round(_positive('max_gap', value) * 1e9))

    @property
    def stamp_tolerance(self) -> float:
        return self._tolerance_ns * 1e-9

    @stamp_tolerance.setter
    def stamp_tolerance(self, value: float) -> None:
        self._tolerance_ns = int(round(_positive('stamp_tolerance', value) * 1e9))

    def _restart(self) -> None:
        self.estimator.reset()
        self._last_ns = None
        self._last_now_ns = None
        self._bad_run = 0
        self._backward_run = 0
        self._sum_gx = self._sum_gz = 0.0
        self.bias_x = self.bias_z = 0.0

    def reset(self) -> None:
        """Start again from the start-up (counters are kept)."""
        self._restart()

    @property
    def stamp_usable(self) -> bool:
        """Whether the last sample's stamp was usable: not dropped as ``stale_stamp`` (not newer
        than the last accepted one) or ``bad_stamp`` (disbelieved). The estimator publishes an
        ``imu/data`` of every such sample: its estimate, or REP-145's "no estimate"."""
        return self.last_event not in (EV_STALE, EV_BAD_STAMP)

    def _time_step(self, stamp_ns: int, now_ns: int | None):
        """The time step of a sample from its stamp: ``(dt [s], event, coast)``, or None when
        the sample is dropped (``last_event`` and its counter set).

        ``event`` is a restart (EV_REINIT_GAP, EV_REINIT_BACK) or None; ``coast``: a gap after
        the start-up, stepped over by ``max_gap`` without a restart.
        """
        if self._last_ns is None:
            return 0.0, None, False                       # the first sample only starts the clock
        c = self.counters
        event = None
        coast = False
        d = stamp_ns - self._last_ns
        dn = None if now_ns is None or self._last_now_ns is None else \
            now_ns - self._last_now_ns                    # how far the receiver's clock moved
        if dn is not None and d > dn + self._tolerance_ns:
            self._bad_run += 1
            if self._bad_run < BAD_STAMP_RESYNC:          # one strange stamp: not believed
                self.last_event = EV_BAD_STAMP
                c['dropped_bad_stamp'] += 1
                return None
        self._bad_run = 0
        if d > self._max_gap_ns:
            if self.estimator.initialised:                # coast over the gap, no restart
                coast = True
                c['gaps'] += 1
                d = self._max_gap_ns
            else:
                event = EV_REINIT_GAP
        elif d < -self._max_gap_ns and (dn is None or dn < -self._max_gap_ns):
            event = EV_REINIT_BACK                        # time jumped back, the clock too
        elif d <= 0:
            self._backward_run = self._backward_run + 1 if d < 0 else 0
            if self._backward_run < BACKWARD_RUN_REINIT:
                self.last_event = EV_STALE
                c['dropped_stale_stamp'] += 1
                return None
            event = EV_REINIT_BACK
        return d * 1e-9, event, coast

    def process(self, stamp_ns: int, gyro, accel, now_ns: int | None = None) -> bool:
        """Feed one raw sample; return True when an estimate for it is available.

        Parameters
        ----------
        stamp_ns : int
            Sample time [ns] (header stamp).
        now_ns : int, optional
            The receiver's clock when the sample arrived [ns] (sim time with the sim); the
            stamp is checked against it (see ``stamp_tolerance``). None or 0: not checked.
        gyro : sequence of 3 float
            Angular velocity (x, y, z) [rad/s].
        accel : sequence of 3 float
            Specific force (x, y, z) [m/s^2].

        ``last_event`` tells what happened (one of the ``EV_*`` names).
        """
        c = self.counters
        c['received'] += 1
        reason = check_sample(gyro, accel, self._gyro_lim, self._accel_lim)
        if reason is not None:
            self.last_event = reason                  # EV_NONFINITE, EV_SATURATED, EV_FREEFALL
            c['dropped_' + reason] += 1
            return False
        if not now_ns:
            now_ns = None
        step = self._time_step(stamp_ns, now_ns)
        if step is None:
            return False
        dt, event, coast = step
        if event is not None:
            c[event] += 1
            self._restart()
            dt = 0.0
        self._backward_run = 0
        self._last_ns = stamp_ns
        self._last_now_ns = now_ns
        gx, gy, gz = gyro
        est = self.estimator
        was_initialised = est.initialised
        if not was_initialised:
            self._sum_gx += gx
            self._sum_gz += gz
        ok = est.update(gy, accel[0], accel[2], dt)
        if not ok:
            if est.init_count == 0:                       # the start-up began again (motion)
                self._sum_gx = self._sum_gz = 0.0
            self.last_event = event or EV_INIT
            return False
        if not was_initialised:
            n = est.init_count
            self.bias_x = self._sum_gx / n
            self.bias_z = self._sum_gz / n
        self.rate_x = gx - self.bias_x
        self.rate_y = gy - est.bias
        self.rate_z = gz - self.bias_z
        self.last_event = EV_GAP if coast else (EV_OUTPUT if event is None else event)
        c['estimated'] += 1
        return True
