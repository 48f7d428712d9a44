"""Bare rclpy relay nodes: the baseline of the loop-latency benchmark.

Each relay plays one node of the graph with the same topics, QoS, executor (``run_node``) and
``use_sim_time`` as the real node, but computes nothing: it forwards the incoming message (same
stamp) to the topics the real node publishes (the estimator's ``/tilt`` and ``~/gyro_bias`` as well as
``/imu/data``). So the baseline's round trip
sim -> imu -> estimator -> controller -> sim (plus the encoders' branch to the controller) is the
cost of DDS and rclpy alone, which the graph's figures are compared with.

Run one relay per process, like the graph:  ``python relay.py {imu,encoders,estimator,controller}``
(``--ros-args`` are passed to rclpy; the bench sets ``use_sim_time``).
"""

from __future__ import annotations

import os
import sys

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray

ROLES = ('imu', 'encoders', 'estimator', 'controller')
# The node names the graph uses for these roles (CONTRACT.md), prefixed so that a baseline never
# looks like the real node in `ros2 node list`.
NODE_NAMES = {'imu': 'relay_imu', 'encoders': 'relay_encoders',
              'estimator': 'relay_tilt_estimator', 'controller': 'relay_balance_controller'}
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)


def _stamp_key(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Relay(Node):
    """One relay of the baseline; ``role`` is one of :data:`ROLES`."""

    def __init__(self, role: str, **node_kwargs):
        if role not in ROLES:
            raise ValueError(f'relay role must be one of {ROLES}, got {role!r}')
        super().__init__(NODE_NAMES[role], **node_kwargs)   # e.g. context= (bench.floor)
        self.role = role
        sensor = qos_profile_sensor_data
        if role == 'imu':
            self._pub = self.create_publisher(Imu, '/imu/data_raw', sensor)
            self.create_subscription(Imu, '/sim/imu', self._pub.publish, sensor)
        elif role == 'encoders':
            self._pub = self.create_publisher(JointState, '/joint_states', sensor)
            self.create_subscription(JointState, '/sim/joint_states', self._pub.publish, sensor)
        elif role == 'estimator':
            self._imu_pub = self.create_publisher(Imu, '/imu/data', sensor)
            self._tilt_pub = self.create_publisher(Float64, '/tilt', sensor)
            self._bias_pub = self.create_publisher(Float64, '~/gyro_bias', sensor)
            self._tilt = Float64()
            self.create_subscription(Imu, '/imu/data_raw', self._on_raw, sensor)
        else:
            # Answer each stamp once, when both the estimate and the joint states of it are in
            # (the real controller's rule, without the timeouts).
            self._pwm_pub = self.create_publisher(Float64MultiArray, '/wheel_pwm', COMMAND_QOS)
            self._imu_stamp = -1
            self._joint_stamp = -1
            self._answered = -1
            self.create_subscription(Imu, '/imu/data', self._on_estimate, sensor)
            self.create_subscription(JointState, '/joint_states', self._on_joints, sensor)

    def _on_raw(self, msg: Imu) -> None:
        self._imu_pub.publish(msg)
        self._tilt.data = float(msg.orientation.y)
        self._tilt_pub.publish(self._tilt)
        self._bias_pub.publish(self._tilt)      # the estimator's third topic per sample

    def _on_estimate(self, msg: Imu) -> None:
        self._imu_stamp = _stamp_key(msg.header.stamp)
        self._maybe_answer()

    def _on_joints(self, msg: JointState) -> None:
        self._joint_stamp = _stamp_key(msg.header.stamp)
        self._maybe_answer()

    def _maybe_answer(self) -> None:
        t = self._imu_stamp
        if t > self._answered and self._joint_stamp >= t:
            self._answered = t
            # A third element (the stamp, ns) lets the bench attribute each answer exactly;
            # the real controller's answers carry no stamp (see bb_bringup.bench.latency).
            self._pwm_pub.publish(Float64MultiArray(data=[0.0, 0.0, float(t)]))


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] not in ROLES:
        print(f'usage: {os.path.basename(argv[0])} {{{",".join(ROLES)}}} [--ros-args ...]',
              file=sys.stderr)
        return 2
    from bb_common.node_runtime import run_node
    return run_node(Relay, argv, role=argv[1])


if __name__ == '__main__':
    sys.exit(main())
