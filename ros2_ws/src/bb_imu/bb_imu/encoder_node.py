"""Node ``encoders``: the wheel encoders between ``/sim/joint_states`` and ``/joint_states``.

A thin shell around :class:`bb_imu.encoder.EncoderModel`: for each ``/sim/joint_states`` sample
it counts the encoder edges the true wheel angles passed and estimates the speeds over the last
``speed_window`` samples, and publishes a ``sensor_msgs/JointState`` with the same joint names,
the counted angle [rad] and the estimated speed [rad/s], stamped with the source stamp.

The first sample initialises the counters (speed 0); a sample with the same stamp as the
previous one is dropped; a stamp that jumps back in time is a sim reset (the counters start
again from that sample); so does a new sim episode (``/sim/episode``, optional,
:mod:`bb_common.episode`), whose earlier-stamped samples are dropped. A sample with non-finite
angles or a bad length is dropped and counted.
Changing a parameter at run time restarts the counters the same way.
"""

from __future__ import annotations

import math
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from bb_common import episode as episodes
from bb_common.node_runtime import model_parameters_callback, run_node
from bb_common.stamps import stamp_ns

from bb_imu.encoder import EncoderConfig, EncoderModel
from bb_imu.messages import joint_state_message

WARN_PERIOD = 5.0  # s (wall clock) between repeated warnings of one kind
_DEFAULTS = EncoderConfig()
_MODEL_PARAMS = ('counts_per_rev', 'reverse_edge_offset', 'speed_window')


class EncoderNode(Node):
    """The ``encoders`` node (see module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('encoders', **kwargs)
        try:
            self._declare_parameters()
        except ParameterException as exc:  # out of a declared range, wrong type
            raise ValueError(f'encoders: {exc}') from exc
        self.config = self._config({n: self.get_parameter(n).value for n in _MODEL_PARAMS})
        self.add_on_set_parameters_callback(model_parameters_callback(
            self, _MODEL_PARAMS, self._config, self._use_config))

        self.model: EncoderModel | None = None
        self.names: list[str] | None = None
        self._last_ns: int | None = None
        self.dropped_invalid = 0
        self.dropped_stale = 0
        self.resets = 0
        self.published = 0
        self.episode = episodes.EpisodeTracker()
        episodes.subscribe(self, self._on_episode)

        self.pub = self.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
        self.sub = self.create_subscription(JointState, '/sim/joint_states', self._on_joints,
                                            qos_profile_sensor_data)
        self.get_logger().info(
            f'encoders: {self.config.counts_per_rev} counts/rev '
            f'(tick {self.config.tick * 1e3:.3f} mrad), reverse edge at '
            f'{self.config.reverse_edge_offset} '
            f'tick, speed over {self.config.speed_window} samples')

    def _declare_parameters(self) -> None:
        d = _DEFAULTS
        self.declare_parameter('counts_per_rev', d.counts_per_rev, ParameterDescriptor(
            description='encoder counts per wheel revolution (562: rising edges of one channel '
                        'as the seed decoded; 2248: full quadrature)',
            integer_range=[IntegerRange(from_value=1, to_value=1_000_000, step=0)]))
        self.declare_parameter('reverse_edge_offset', d.reverse_edge_offset, ParameterDescriptor(
            description='position within a tick of the edge counted when turning backward, '
                        'ticks: 0.5 = the seed decoder (interrupt on the rising edge of A only), '
                        '0 = full quadrature',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.99, step=0.0)]))
        self.declare_parameter('speed_window', d.speed_window, ParameterDescriptor(
            description='speed from the count difference over this many samples (seed: 10)',
            integer_range=[IntegerRange(from_value=1, to_value=1000, step=0)]))

    @staticmethod
    def _config(values: dict) -> EncoderConfig:
        try:
            return EncoderConfig(**values)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'encoders: {exc}') from exc

    def _use_config(self, config: EncoderConfig) -> None:
        self.config = config
        self.model = None  # counters start again at the next sample

    def _on_episode(self, ep) -> None:
        if self.episode.heard(ep):
            self.resets += 1
            self.model = None      # the episode's first sample starts the counters (speed 0)
            self.get_logger().info(f'sim episode {ep.number} ({ep.reason}): counters restart')

    def _on_joints(self, msg: JointState) -> None:
        names = list(msg.name)
        angles = list(msg.position)
        # one warning call per reason: rclpy throttles per call site
        if not names or len(angles) != len(names):
            self.dropped_invalid += 1
            self.get_logger().warning(
                f'dropped a /sim/joint_states sample: {len(names)} names but {len(angles)} '
                f'positions (dropped so far: {self.dropped_invalid})',
                throttle_duration_sec=WARN_PERIOD)
            return
        if not all(math.isfinite(a) for a in angles):
            self.dropped_invalid += 1
            self.get_logger().warning(
                f'dropped a /sim/joint_states sample: non-finite position (dropped so far: '
                f'{self.dropped_invalid})', throttle_duration_sec=WARN_PERIOD)
            return
        t = stamp_ns(msg.header.stamp)
        if self.episode.is_old(t):
            self.dropped_stale += 1
            return
        dt = None
        if self.model is None or names != self.names:
            if self.names is not None and names != self.names:
                self.get_logger().warning(f'joint names changed to {names}: counters restarted')
            self.model = EncoderModel(self.config, n=len(names))
            self.names = names
        elif t == self._last_ns:
            self.dropped_stale += 1
            self.get_logger().warning(
                f'dropped a /sim/joint_states sample with a repeated stamp (dropped so far: '
                f'{self.dropped_stale})', throttle_duration_sec=WARN_PERIOD)
            return
        elif t < self._last_ns:
            self.resets += 1
            self.model.reset()
            self.get_logger().info(
                f'/sim/joint_states stamp went back in time ({t * 1e-9:.6f} s): sim reset, '
                f'counters restarted (resets: {self.resets})')
        else:
            dt = (t - self._last_ns) * 1e-9
        self._last_ns = t
        position, velocity = self.model.update(angles, dt)
        out = joint_state_message(msg.header.stamp, msg.header.frame_id, names, position,
                                  velocity)
        self.pub.publish(out)
        self.published += 1


def main(args=None):
    sys.exit(run_node(EncoderNode, args))


if __name__ == '__main__':
    main()
