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

from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from bb_common import episode as episodes
from bb_common.node_params import NodeParameters
from bb_common.node_runtime import run_node
from bb_common.parameters import Param, ParamTable
from bb_common.stamps import stamp_ns
from bb_common.throttled_log import ThrottledLogger

from bb_imu.encoder import EncoderConfig, EncoderModel
from bb_imu.messages import joint_state_message

WARN_PERIOD = 5.0  # s (wall clock) between repeated warnings of one kind
_DEFAULTS = EncoderConfig()


def _model_problem(values: dict) -> str | None:
    try:
        EncoderConfig(**values)
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


#: The encoders node's parameters (config/imu.yaml holds the same defaults: a test checks); the
#: model's own rules are EncoderConfig's, its cross-check.
PARAMS = ParamTable((
    Param('counts_per_rev', _DEFAULTS.counts_per_rev, 'encoder counts per wheel revolution (562: '
          'rising edges of one channel as the report decoded; 2248: full quadrature)',
          range=(1, 1_000_000)),
    Param('reverse_edge_offset', _DEFAULTS.reverse_edge_offset, 'position within a tick of the '
          'edge counted when turning backward: 0.5 = the report\'s decoder (interrupt on the '
          'rising edge of A only), 0 = full quadrature', 'ticks', range=(0.0, 0.99)),
    Param('speed_window', _DEFAULTS.speed_window, 'speed from the count difference over this '
          'many samples (report: 10)', range=(1, 1000)),
), validate=_model_problem)


class EncoderNode(Node):
    """The ``encoders`` node (see module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('encoders', **kwargs)
        self._throttled = ThrottledLogger(self.get_logger())
        # ValueError (a refused value, with the reason) -> exit status 2
        self._params = NodeParameters(self, PARAMS, self._apply_parameters)
        self.config = EncoderConfig(**self._params.values)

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

    def _apply_parameters(self, values: dict, changed: dict) -> None:
        """NodeParameters' apply: a checked change restarts the counters with it."""
        self._use_config(EncoderConfig(**values))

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
            self._throttled.warning(
                f'dropped a /sim/joint_states sample: {len(names)} names but {len(angles)} '
                f'positions (dropped so far: {self.dropped_invalid})', WARN_PERIOD)
            return
        if not all(math.isfinite(a) for a in angles):
            self.dropped_invalid += 1
            self._throttled.warning(
                f'dropped a /sim/joint_states sample: non-finite position (dropped so far: '
                f'{self.dropped_invalid})', WARN_PERIOD)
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
            self._throttled.warning(
                f'dropped a /sim/joint_states sample with a repeated stamp (dropped so far: '
                f'{self.dropped_stale})', WARN_PERIOD)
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
