"""Parameters of the tilt estimator nodes: names, defaults, ranges, meaning (no rclpy).

One table for both executables; the node declares from it and ``config/estimator.yaml``
repeats its defaults (a unit test keeps the two equal). All values SI / radians.
"""

from __future__ import annotations

from dataclasses import dataclass

from bb_kalman.accel_angle import DEFAULT_ACCEL_RANGE_G, DEFAULT_GYRO_RANGE_DPS
from bb_kalman.complementary import DEFAULT_TIME_CONSTANT
from bb_kalman.estimator import (
    DEFAULT_INIT_MAX_RATE_STD, DEFAULT_INIT_MAX_TILT, DEFAULT_INIT_SAMPLES, DEFAULT_MAX_GAP,
    DEFAULT_STAMP_TOLERANCE)
from bb_kalman.model_kalman import (
    DATASHEET_ACCEL_NOISE_DENSITY, DATASHEET_GYRO_NOISE_DENSITY, DEFAULT_COMMAND_TIMEOUT,
    DEFAULT_GATE, DEFAULT_MAX_REJECTIONS, DISTURBANCE_FORCE_DENSITY, ENCODER_COUNTS_PER_REV,
    PWM_VOLTAGE_SIGMA, SEED_BIAS_WALK)
from bb_kalman.tilt_kalman import DEFAULT_P0, DEFAULT_Q_ANGLE, DEFAULT_Q_BIAS, DEFAULT_R

NODE_NAME = 'tilt_estimator'


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float | int
    description: str
    low: float | int
    high: float | int
    read_only: bool = False
    positive: bool = True   # 0 allowed by the range but refused: must be > 0


COMMON = (
    ParamSpec('init_samples', DEFAULT_INIT_SAMPLES,
              'stationary samples averaged at start-up (gyro bias, initial angle); '
              'takes effect at the next (re-)initialisation', 1, 100000),
    ParamSpec('init_max_rate_std', DEFAULT_INIT_MAX_RATE_STD,
              'largest standard deviation [rad/s] of the start-up gyro rates; a start-up that '
              'spreads more (the sensor moved) is discarded and begun again', 0.0, 100.0),
    ParamSpec('init_max_tilt', DEFAULT_INIT_MAX_TILT,
              'largest |tilt| [rad] of the body at start-up; a start-up on a body tilted more '
              '(lying on the ground) is discarded and begun again', 0.0, 1.5),
    ParamSpec('max_gap', DEFAULT_MAX_GAP,
              'stamp gap [s] beyond which the filter coasts over a gap in the samples (one step '
              'of max_gap, covariance grown) or, during the start-up, restarts it; time jumping '
              'back by more than this re-initialises; at least 0.01 s (two periods of the '
              '200 Hz loop: a smaller one makes every sample a gap, the start-up never ends)',
              0.01, 3600.0),
    ParamSpec('stamp_tolerance', DEFAULT_STAMP_TOLERANCE,
              'a sample whose stamp moved more than this [s] away from the node\'s clock since '
              'the last accepted one is dropped and counted (a stamp is a claim)', 0.0, 3600.0),
    ParamSpec('accel_range_g', DEFAULT_ACCEL_RANGE_G,
              'accelerometer full scale [g]; a sample with an axis at full scale is dropped',
              0.0, 64.0, read_only=True),
    ParamSpec('gyro_range_dps', DEFAULT_GYRO_RANGE_DPS,
              'gyro full scale [deg/s]; a sample with an axis at full scale is dropped',
              0.0, 10000.0, read_only=True),
)

KALMAN = (
    ParamSpec('q_angle', DEFAULT_Q_ANGLE,
              'process noise of the angle per second [rad^2/s] (seed Q_angle 0.03 deg^2/s)',
              0.0, 1.0),
    ParamSpec('q_bias', DEFAULT_Q_BIAS,
              'process noise of the gyro bias per second [(rad/s)^2/s] (seed Q_gyro 0.01)',
              0.0, 1.0),
    ParamSpec('r_measure', DEFAULT_R,
              'variance of the accelerometer angle [rad^2] (seed R 0.05 deg^2)', 0.0, 1.0),
    ParamSpec('p0', DEFAULT_P0,
              'diagonal of the initial covariance P0 = p0*I [rad^2, (rad/s)^2] '
              '(seed sketch 5 deg^2); takes effect at the next (re-)initialisation', 0.0, 100.0),
)

COMPLEMENTARY = (
    ParamSpec('time_constant', DEFAULT_TIME_CONSTANT,
              'time constant tau [s]: beta = tau/(tau + dt) (seed eq. 33)', 0.0, 100.0),
)

MODEL = (
    ParamSpec('accel_noise_density', DATASHEET_ACCEL_NOISE_DENSITY,
              'accelerometer white noise per axis [m/s^2/sqrt(Hz)] (MPU-6050 datasheet '
              '400 ug/sqrt(Hz))', 0.0, 1.0),
    ParamSpec('gyro_noise_density', DATASHEET_GYRO_NOISE_DENSITY,
              'gyro white noise [rad/s/sqrt(Hz)] (MPU-6050 datasheet 0.005 deg/s/sqrt(Hz))',
              0.0, 1.0),
    ParamSpec('bias_walk', SEED_BIAS_WALK,
              'gyro bias random walk [rad/s/sqrt(s)] (the seed Q_gyro 0.01 (deg/s)^2/s)',
              0.0, 1.0),
    ParamSpec('encoder_counts_per_rev', ENCODER_COUNTS_PER_REV,
              'encoder counts per wheel revolution (its tick sets the angle noise); read at '
              'start', 1, 1000000, read_only=True),
    ParamSpec('voltage_sigma', PWM_VOLTAGE_SIGMA,
              'std of the motor voltage against the command [V] (8-bit PWM at 12 V: '
              '0.047 V / sqrt(12))', 0.0, 12.0),
    ParamSpec('force_density', DISTURBANCE_FORCE_DENSITY,
              'white disturbance force on the body [N/sqrt(Hz)] (the model error measured '
              'against the plant, docs/estimation.md)', 0.0, 100.0),
    ParamSpec('gate', DEFAULT_GATE,
              'chi-square gate per measured component on the normalised innovation '
              '(accelerometer samples beyond it are not used; gyro jumps are impulses)',
              0.0, 1.0e6),
    ParamSpec('max_rejections', DEFAULT_MAX_REJECTIONS,
              'rejected accelerometer samples in a row after which the next is used', 1, 100000),
    ParamSpec('command_timeout', DEFAULT_COMMAND_TIMEOUT,
              'a /wheel_pwm command older than this [s, sim time] counts as 0 V', 0.0, 10.0),
    ParamSpec('joint_state_wait', 0.02,
              'wall time [s] an IMU sample waits for the /joint_states of its stamp (while '
              'joint states flow) before it is used without', 0.0, 1.0),
)

PARAMS = {'kalman': COMMON + KALMAN, 'complementary': COMMON + COMPLEMENTARY,
          'model': COMMON + MODEL}


def validate(spec: ParamSpec, value) -> str | None:
    """Why ``value`` is refused for ``spec``, or ``None`` when it is acceptable."""
    is_int = isinstance(spec.default, int)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f'{spec.name} must be a number, got {value!r}'
    if is_int and not isinstance(value, int):
        return f'{spec.name} must be an integer, got {value!r}'
    if value != value:
        return f'{spec.name} must not be NaN'
    if spec.positive and not value > 0:
        return f'{spec.name} must be > 0, got {value!r}'
    if not spec.low <= value <= spec.high:
        return f'{spec.name} must be in [{spec.low}, {spec.high}], got {value!r}'
    return None
