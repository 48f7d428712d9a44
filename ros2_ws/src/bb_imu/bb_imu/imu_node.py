"""Node ``imu``: the simulated MPU-6050 between the ideal ``/sim/imu`` and ``/imu/data_raw``.

A thin shell around :class:`bb_imu.mpu6050.Mpu6050`: for each ``/sim/imu`` sample it takes the
ideal specific force and angular velocity, lets the model add bias, noise, quantisation and
saturation, and publishes a ``sensor_msgs/Imu`` (REP-145: SI units, no orientation so
``orientation_covariance[0] = -1``, diagonal covariances of the white noise plus quantisation)
with the stamp of the sample it came from and frame ``imu_link``.

Time: ``dt`` comes from the stamps. The first sample only starts the clock (nothing is
published for it); a sample with the same stamp as the previous one is dropped; a stamp that
jumps back in time is a sim reset: the model starts again exactly as at start-up (same seed,
same sequences) and that sample restarts the clock. A new sim episode (``/sim/episode``, optional,
:mod:`bb_common.episode`: a reset, while sim time runs on) restarts the model the same way; its
first sample is published, and samples stamped before the episode are dropped (counted).
Non-finite samples are dropped and counted.
Changing a model parameter at run time rebuilds the model the same way.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from bb_common import episode as episodes
from bb_common.node_params import NodeParameters
from bb_common.node_runtime import run_node
from bb_common.parameters import Param, ParamTable
from bb_common.stamps import stamp_ns
from bb_common.throttled_log import ThrottledLogger

from bb_imu.messages import IMU_FRAME_ID, imu_message
from bb_imu.mpu6050 import ACCEL_SENSITIVITY, GYRO_SENSITIVITY, Mpu6050, Mpu6050Config

FRAME_ID = IMU_FRAME_ID
WARN_PERIOD = 5.0  # s (wall clock) between repeated warnings of one kind

_DEFAULTS = Mpu6050Config()
_MODEL_PARAMS = ('seed', 'accel_range_g', 'gyro_range_dps', 'accel_noise_density',
                 'gyro_noise_density', 'accel_bias', 'gyro_bias', 'gyro_bias_sigma',
                 'gyro_bias_random_walk')


def model_config(values: dict) -> Mpu6050Config:
    """The model's configuration from the node's parameter values (ValueError: the reason)."""
    return Mpu6050Config(**{name: values[name] for name in _MODEL_PARAMS})


def _model_problem(values: dict) -> str | None:
    try:
        model_config(values)
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


#: The imu node's parameters (config/imu.yaml holds the same defaults: a test checks); the
#: model's own rules (full scales, 3 bias axes) are Mpu6050Config's, its cross-check.
PARAMS = ParamTable((
    Param('seed', _DEFAULTS.seed, 'seed of every random process of the IMU model '
          '(np.random.default_rng)', range=(0, 2**31 - 1)),
    Param('accel_range_g', _DEFAULTS.accel_range_g,
          f'accelerometer full scale: one of {sorted(ACCEL_SENSITIVITY)}', 'g', range=(2, 16)),
    Param('gyro_range_dps', _DEFAULTS.gyro_range_dps,
          f'gyroscope full scale: one of {sorted(GYRO_SENSITIVITY)}', 'deg/s',
          range=(250, 2000)),
    Param('accel_noise_density', _DEFAULTS.accel_noise_density, 'accelerometer white noise '
          'density per axis (sigma per sample = density * sqrt(rate / 2))', 'm/s^2/sqrt(Hz)',
          range=(0.0, 1.0)),
    Param('gyro_noise_density', _DEFAULTS.gyro_noise_density,
          'gyro white noise density per axis', 'rad/s/sqrt(Hz)', range=(0.0, 0.1)),
    Param('accel_bias', list(_DEFAULTS.accel_bias), 'constant accelerometer bias [x, y, z]',
          'm/s^2'),
    Param('gyro_bias', list(_DEFAULTS.gyro_bias), 'constant part of the gyro bias [x, y, z]',
          'rad/s'),
    Param('gyro_bias_sigma', _DEFAULTS.gyro_bias_sigma, 'std of a random constant gyro bias '
          'drawn per axis from the seed', 'rad/s', range=(0.0, 1.0)),
    Param('gyro_bias_random_walk', _DEFAULTS.gyro_bias_random_walk,
          'gyro bias random walk density', 'rad/s/sqrt(s)', range=(0.0, 0.1)),
    Param('frame_id', FRAME_ID, 'frame_id of /imu/data_raw', read_only=True),
), validate=_model_problem)


class ImuNode(Node):
    """The ``imu`` node (see module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('imu', **kwargs)
        self._throttled = ThrottledLogger(self.get_logger())
        # ValueError (a refused value, with the reason) -> exit status 2
        self._params = NodeParameters(self, PARAMS, self._apply_parameters)
        self.model = Mpu6050(model_config(self._params.values))
        self.frame_id = self._params['frame_id']

        self.dropped_nonfinite = 0
        self.dropped_stale = 0
        self.resets = 0
        self.saturated = 0
        self.published = 0
        self._last_ns: int | None = None
        self._period_ns: int | None = None    # the newest sample spacing
        self.episode = episodes.EpisodeTracker()
        episodes.subscribe(self, self._on_episode)

        self.pub = self.create_publisher(Imu, '/imu/data_raw', qos_profile_sensor_data)
        self.sub = self.create_subscription(Imu, '/sim/imu', self._on_sim_imu,
                                            qos_profile_sensor_data)
        cfg = self.model.config
        self.get_logger().info(
            f'MPU-6050 model: +-{cfg.accel_range_g} g, +-{cfg.gyro_range_dps} deg/s, '
            f'seed {cfg.seed}, accel {cfg.accel_noise_density:.4g} m/s^2/sqrt(Hz), '
            f'gyro {cfg.gyro_noise_density:.4g} rad/s/sqrt(Hz), gyro bias '
            f'{np.round(self.model.gyro_bias, 6).tolist()} rad/s')

    def _apply_parameters(self, values: dict, changed: dict) -> None:
        """NodeParameters' apply: a checked change of the model rebuilds it."""
        self._use_config(model_config(values))

    def _use_config(self, config: Mpu6050Config) -> None:
        self.model = Mpu6050(config)
        self._last_ns = None  # the next sample starts the clock again

    def _on_episode(self, ep) -> None:
        if not self.episode.heard(ep):
            return
        self.resets += 1
        self.model.reset()
        # the episode's first sample is published, one usual period after a virtual last one
        self._last_ns = None if self._period_ns is None else ep.start_ns - self._period_ns
        self.get_logger().info(f'sim episode {ep.number} ({ep.reason}): IMU model restarted '
                               f'(resets: {self.resets})')

    def _on_sim_imu(self, msg: Imu) -> None:
        f = (msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z)
        w = (msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z)
        if not all(math.isfinite(v) for v in f + w):
            self.dropped_nonfinite += 1
            self._throttled.warning(
                f'dropped a non-finite /sim/imu sample (dropped so far: '
                f'{self.dropped_nonfinite})', WARN_PERIOD)
            return
        t = stamp_ns(msg.header.stamp)
        if self.episode.is_old(t):
            self.dropped_stale += 1
            return
        if self._last_ns is None:
            self._last_ns = t  # the first sample only starts the clock
            return
        if t == self._last_ns:
            self.dropped_stale += 1
            self._throttled.warning(
                f'dropped a /sim/imu sample with a repeated stamp (dropped so far: '
                f'{self.dropped_stale})', WARN_PERIOD)
            return
        if t < self._last_ns:
            # Time went back: the sim was reset. Start again as at start-up.
            self.resets += 1
            self.model.reset()
            self._last_ns = t
            self.get_logger().info(
                f'/sim/imu stamp went back in time ({t * 1e-9:.6f} s): sim reset, IMU model '
                f'restarted (resets: {self.resets})')
            return
        self._period_ns = t - self._last_ns
        dt = (t - self._last_ns) * 1e-9
        self._last_ns = t
        sample = self.model.sample(f, w, dt)
        if sample.saturated:
            self.saturated += 1
            self._throttled.warning(
                f'IMU saturated (accel axes {sample.accel_saturated.tolist()}, gyro axes '
                f'{sample.gyro_saturated.tolist()}; saturated samples so far: {self.saturated})',
                WARN_PERIOD)
        self.pub.publish(self._message(msg.header.stamp, sample, dt))
        self.published += 1

    def _message(self, stamp, sample, dt: float) -> Imu:
        cfg = self.model.config
        return imu_message(stamp, sample.linear_acceleration, sample.angular_velocity,
                           cfg.accel_variance(dt), cfg.gyro_variance(dt), self.frame_id)

def main(args=None):
    sys.exit(run_node(ImuNode, args))


if __name__ == '__main__':
    main()
