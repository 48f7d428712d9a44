"""Parameters of the tilt estimator nodes: names, defaults, ranges, meaning (no rclpy).

One :class:`bb_common.parameters.ParamTable` per filter kind (the common part plus the
filter's own); the node declares from it (:class:`bb_common.node_params.NodeParameters`) and
``config/estimator.yaml`` repeats its defaults (a unit test keeps the two equal). All values SI /
radians. Every number but the ranges' lower bounds of 0 must be > 0 (``positive``), except
the drive train's dead zone and backlash (0: ideal motors).
"""

from __future__ import annotations

from functools import partial

from bb_common.parameters import Param as _Param
from bb_common.parameters import ParamTable

from bb_kalman.accel_angle import DEFAULT_ACCEL_RANGE_G, DEFAULT_GYRO_RANGE_DPS
from bb_kalman.complementary import DEFAULT_TIME_CONSTANT
from bb_kalman.estimator import (
    DEFAULT_INIT_MAX_RATE_STD, DEFAULT_INIT_MAX_TILT, DEFAULT_INIT_SAMPLES, DEFAULT_MAX_GAP,
    DEFAULT_STAMP_TOLERANCE)
from bb_kalman.model_kalman import (
    DATASHEET_ACCEL_NOISE_DENSITY, DATASHEET_GYRO_NOISE_DENSITY, DEFAULT_COMMAND_TIMEOUT,
    LIVE_COMMAND_DELAY,
    DEFAULT_GATE, DEFAULT_MAX_REJECTIONS, DISTURBANCE_FORCE_DENSITY, ENCODER_COUNTS_PER_REV,
    PWM_VOLTAGE_SIGMA, REPORT_BIAS_WALK)
from bb_kalman.tilt_kalman import DEFAULT_P0, DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R
from bb_kalman.tuning import tuning_problem

NODE_NAME = 'tilt_estimator'


# Every estimator number must be > 0: a zero noise, time constant or gate is not a filter.
Param = partial(_Param, positive=True)


COMMON = (
    Param('init_samples', DEFAULT_INIT_SAMPLES,
          'stationary samples averaged at start-up (gyro bias, initial angle); takes effect at '
          'the next (re-)initialisation', range=(1, 100000)),
    Param('init_max_rate_std', DEFAULT_INIT_MAX_RATE_STD,
          'largest standard deviation of the start-up gyro rates; a start-up that spreads more '
          '(the sensor moved) is discarded and begun again', 'rad/s', range=(0.0, 100.0)),
    Param('init_max_tilt', DEFAULT_INIT_MAX_TILT,
          'largest |tilt| of the body at start-up; a start-up on a body tilted more (lying on '
          'the ground) is discarded and begun again', 'rad', range=(0.0, 1.5)),
    Param('max_gap', DEFAULT_MAX_GAP,
          'stamp gap beyond which the filter coasts over a gap in the samples (one step of '
          'max_gap, covariance grown) or, during the start-up, restarts it; time jumping back by '
          'more than this re-initialises; at least 0.01 s (two periods of the 200 Hz loop: a '
          'smaller one makes every sample a gap, the start-up never ends)', 's',
          range=(0.01, 3600.0)),
    Param('stamp_tolerance', DEFAULT_STAMP_TOLERANCE,
          'a sample whose stamp moved more than this away from the node\'s clock since the last '
          'accepted one is dropped and counted (a stamp is a claim)', 's', range=(0.0, 3600.0)),
    Param('accel_range_g', DEFAULT_ACCEL_RANGE_G,
          'accelerometer full scale; a sample with an axis at full scale is dropped', 'g',
          range=(0.0, 64.0), read_only=True),
    Param('gyro_range_dps', DEFAULT_GYRO_RANGE_DPS,
          'gyro full scale; a sample with an axis at full scale is dropped', 'deg/s',
          range=(0.0, 10000.0), read_only=True),
    _Param('allow_unsafe_tuning', False,
           'accept a filter tuning that is valid but makes the estimate diverge or useless '
           '(bb_kalman.tuning: no positive-definite steady-state Riccati solution, an error that '
           'decays slower than 60 s, an accelerometer weight >= 0.5 per sample); false: '
           'refused with the reason'),
)

KALMAN = (
    Param('q_angle', DEFAULT_Q_ANGLE,
          'process noise of the angle per second (report Q_angle 0.03 deg^2/s)', 'rad^2/s',
          range=(0.0, 1.0)),
    Param('q_bias', DEFAULT_Q_BIAS,
          'process noise of the gyro bias per second (report Q_gyro 0.01)', '(rad/s)^2/s',
          range=(0.0, 1.0)),
    Param('r_measure', DEFAULT_R,
          'variance of the accelerometer angle (report R 0.05 deg^2)', 'rad^2', range=(0.0, 1.0)),
    Param('p0', DEFAULT_P0,
          'diagonal of the initial covariance P0 = p0*I (report sketch 5 deg^2); takes effect at '
          'the next (re-)initialisation', 'rad^2, (rad/s)^2', range=(0.0, 100.0)),
)

COMPLEMENTARY = (
    Param('time_constant', DEFAULT_TIME_CONSTANT,
          'time constant tau: beta = tau/(tau + dt) (report eq. 33)', 's', range=(0.0, 100.0)),
)

MODEL = (
    Param('accel_noise_density', DATASHEET_ACCEL_NOISE_DENSITY,
          'accelerometer white noise per axis (MPU-6050 datasheet 400 ug/sqrt(Hz))',
          'm/s^2/sqrt(Hz)', range=(0.0, 1.0)),
    Param('gyro_noise_density', DATASHEET_GYRO_NOISE_DENSITY,
          'gyro white noise (MPU-6050 datasheet 0.005 deg/s/sqrt(Hz))', 'rad/s/sqrt(Hz)',
          range=(0.0, 1.0)),
    Param('bias_walk', REPORT_BIAS_WALK,
          'gyro bias random walk (the report\'s Q_gyro 0.01 (deg/s)^2/s)', 'rad/s/sqrt(s)',
          range=(0.0, 1.0)),
    Param('encoder_counts_per_rev', ENCODER_COUNTS_PER_REV,
          'encoder counts per wheel revolution (its tick sets the angle noise); read at start',
          range=(1, 1000000), read_only=True),
    Param('voltage_sigma', PWM_VOLTAGE_SIGMA,
          'std of the motor voltage against the command (8-bit PWM at 12 V: 0.047 V / sqrt(12))',
          'V', range=(0.0, 12.0)),
    Param('force_density', DISTURBANCE_FORCE_DENSITY,
          'white disturbance force on the body (the model error measured against the plant, '
          'docs/estimation.md)', 'N/sqrt(Hz)', range=(0.0, 100.0)),
    Param('gate', DEFAULT_GATE,
          'chi-square gate per measured component on the normalised innovation (accelerometer '
          'samples beyond it are not used; gyro jumps are impulses)', range=(0.0, 1.0e6)),
    Param('max_rejections', DEFAULT_MAX_REJECTIONS,
          'rejected accelerometer samples in a row after which the next is used',
          range=(1, 100000)),
    Param('command_delay', LIVE_COMMAND_DELAY,
          'longest time from an IMU sample to its command acting on the motors (live: unknown '
          'within it, so a change of command makes that step\'s voltage uncertain); 0: at the '
          'sample (lockstep, which the launcher sets)', 's', range=(0.0, 1.0), positive=False),
    Param('command_timeout', DEFAULT_COMMAND_TIMEOUT,
          'a /wheel_pwm command older than this counts as 0 V', 's (sim time)',
          range=(0.0, 10.0)),
    Param('motor_dead_zone', 0.0,
          'the robot\'s motor dead zone: duty magnitude below which a motor gets no voltage (the '
          'sim\'s motor_dead_zone; the report\'s drive train 10/255)', range=(0.0, 0.99),
          positive=False),
    Param('gear_backlash', 0.0,
          'the robot\'s total gear play between motor and wheel (the sim\'s gear_backlash; the '
          'report\'s drive train 0.05 rad)', 'rad', range=(0.0, 0.5), positive=False),
    Param('joint_state_wait', 0.0,
          'wall time an IMU sample waits for the /joint_states of its stamp (while joint states '
          'flow) before it is used without; 0: never waits, a joint state that comes after its '
          'sample is used then (real time, a robot); a lockstep run sets it so that every sample '
          'gets its own', 's', range=(0.0, 1.0), positive=False),
)

#: node parameter name -> the core's name, where they differ (bb_kalman.tuning judges cores)
CORE_NAMES = {'r_measure': 'r'}


def unsafe_tuning(kind: str, values: dict) -> str | None:
    """Why the node parameter ``values`` of an estimator of ``kind`` are a dangerous tuning
    (:func:`bb_kalman.tuning.tuning_problem`), or None (also when ``allow_unsafe_tuning``)."""
    if values.get('allow_unsafe_tuning'):
        return None
    problem = tuning_problem(kind, {CORE_NAMES.get(k, k): v for k, v in values.items()})
    return None if problem is None else f'{problem}; set allow_unsafe_tuning true to run it anyway'


#: The parameters of each filter kind's node. A rule between a filter's parameters (a tuning
#: that would make it diverge, bb_kalman.tuning) is its table's ``validate(values)`` hook.
PARAMS = {'kalman': ParamTable(COMMON + KALMAN, partial(unsafe_tuning, 'kalman')),
          'complementary': ParamTable(COMMON + COMPLEMENTARY,
                                      partial(unsafe_tuning, 'complementary')),
          'model': ParamTable(COMMON + MODEL, partial(unsafe_tuning, 'model'))}
