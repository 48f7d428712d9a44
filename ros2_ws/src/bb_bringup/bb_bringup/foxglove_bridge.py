"""``ros2 run bb_bringup foxglove_bridge``: the live graph over the Foxglove WebSocket protocol.

Serves every topic of the graph (found again every ``discovery_period`` seconds) as a channel
with ``cdr`` message encoding and its ``ros2msg`` schema (:func:`bb_ros2cli.msgdefs.full_definition`),
the raw CDR bytes as they come off the wire, logged at the node's clock (sim time under the
simulator). Beside them, what the layout ``docs/foxglove/balancebot.json`` draws:

- ``/live/tf`` (foxglove.FrameTransforms): ``world -> base_link -> left_wheel / right_wheel``
  posed from the true tilt ``/sim/tilt`` and wheel angles ``/sim/joint_states``
  (:mod:`bb_bringup.live_view`), at most ``view_rate`` per second of sim time;
- ``/live/robot`` (foxglove.SceneUpdate): the body box and the wheels in those frames;
- ``/robot_description`` (std_msgs/msg/String): the URDF (``bb_description.urdf``), for a 3D
  panel's URDF layer; both of these once a second, so that a late client gets them;
- ``/live/wheel_travel`` (JSON ``{truth, encoders}``, m): ``r (phi + theta)`` from the truth
  and from ``/joint_states`` with ``/tilt``;
- ``/live/accel_tilt`` (JSON ``{tilt}``, rad): the accelerometer's own angle of ``/imu/data_raw``;
- ``/live/controller`` (JSON): ``/balance_controller/status`` decoded (``mode``, ``armed``, ...).

Parameters: ``address`` (default ``127.0.0.1``: this machine only; ``0.0.0.0`` serves every
interface), ``port`` (default 8765), ``discovery_period``, ``view_rate``, and the robot's
``robot.*`` (its shape). A port that cannot be bound is refused with exit status 2.
"""

from __future__ import annotations

import json

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, FrameTransform,
                               FrameTransforms, Pose, Quaternion, SceneEntity, SceneUpdate,
                               Timestamp, Vector3)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, String

from bb_bringup import live_view
from bb_ros2cli.msgdefs import full_definition, full_name, import_message
from bb_common.node_params import NodeParameters
from bb_common.node_runtime import run_node
from bb_common.parameters import Param, ParamTable
from bb_common.robot_ros import declare_robot_params
from bb_description.urdf import robot_urdf
from bb_kalman.accel_angle import accel_pitch

ADDRESS = '127.0.0.1'
PORT = 8765
DISCOVERY_PERIOD = 1.0   # s (wall clock)
VIEW_RATE = 50.0         # transforms per second of sim time, at most
STATIC_PERIOD = 1.0      # s (wall clock): the scene and the URDF again
ROBOT_DESCRIPTION = '/robot_description'
# The channels the bridge adds (what docs/foxglove/balancebot.json draws beside the topics).
TF_TOPIC, SCENE_TOPIC = '/live/tf', '/live/robot'
TRAVEL_TOPIC, ACCEL_TOPIC, CONTROLLER_TOPIC = ('/live/wheel_travel', '/live/accel_tilt',
                                               '/live/controller')
# Best effort, keep last 10: matches every publisher (reliable or not, volatile or latched).
BRIDGE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.BEST_EFFORT)

_TRAVEL_SCHEMA = {'type': 'object', 'properties': {
    'truth': {'type': 'number', 'description': 'true axle travel, m'},
    'encoders': {'type': ['number', 'null'], 'description': 'travel from /joint_states and /tilt, m'}}}
_ACCEL_SCHEMA = {'type': 'object', 'properties': {
    'tilt': {'type': 'number', 'description': 'atan2(-ax, az) of /imu/data_raw, rad'}}}
_CONTROLLER_SCHEMA = {'type': 'object', 'properties': {
    'mode': {'type': 'string'}, 'armed': {'type': 'boolean'}, 'fallen': {'type': 'boolean'},
    'saturated': {'type': 'boolean'}, 'motors_cut': {'type': 'boolean'}}}
JSON_SCHEMAS = {TRAVEL_TOPIC: _TRAVEL_SCHEMA, ACCEL_TOPIC: _ACCEL_SCHEMA,
                CONTROLLER_TOPIC: _CONTROLLER_SCHEMA}
FOXGLOVE_SCHEMAS = {TF_TOPIC: 'foxglove.FrameTransforms', SCENE_TOPIC: 'foxglove.SceneUpdate'}


def ros2msg_schema(type_name: str) -> foxglove.Schema:
    """The Foxglove schema of a ROS 2 message type: its full ``ros2msg`` definition."""
    return foxglove.Schema(name=full_name(type_name), encoding='ros2msg',
                           data=full_definition(type_name).encode('utf-8'))


def _timestamp(ns: int) -> Timestamp:
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def scene_update(p, ns: int) -> SceneUpdate:
    """The robot's primitives (:func:`bb_bringup.live_view.robot_primitives`) as a SceneUpdate."""
    entities = []
    for i, s in enumerate(live_view.robot_primitives(p)):
        pose = Pose(position=Vector3(x=s.position[0], y=s.position[1], z=s.position[2]),
                    orientation=Quaternion(x=s.orientation[0], y=s.orientation[1],
                                           z=s.orientation[2], w=s.orientation[3]))
        size = Vector3(x=s.size[0], y=s.size[1], z=s.size[2])
        color = Color(r=s.rgba[0], g=s.rgba[1], b=s.rgba[2], a=s.rgba[3])
        shape = (CubePrimitive(pose=pose, size=size, color=color) if s.kind == 'cube' else
                 CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0,
                                   color=color))
        entities.append(SceneEntity(
            timestamp=_timestamp(ns), frame_id=s.frame, id=f'balancebot/{i}', frame_locked=True,
            cubes=[shape] if s.kind == 'cube' else [],
            cylinders=[shape] if s.kind == 'cylinder' else []))
    return SceneUpdate(entities=entities)


def frame_transforms(transforms, ns: int) -> FrameTransforms:
    """:class:`bb_bringup.live_view.Transform` list -> foxglove.FrameTransforms at ``ns``."""
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=_timestamp(ns), parent_frame_id=t.parent, child_frame_id=t.child,
                       translation=Vector3(x=t.translation[0], y=t.translation[1],
                                           z=t.translation[2]),
                       rotation=Quaternion(x=t.rotation[0], y=t.rotation[1], z=t.rotation[2],
                                           w=t.rotation[3]))
        for t in transforms])


#: The bridge's parameters (all read at start).
PARAMS = ParamTable((
    Param('address', ADDRESS, 'address the WebSocket server binds to (127.0.0.1: this machine '
          'only)', read_only=True),
    Param('port', PORT, 'TCP port of the WebSocket server (0: any free port)', range=(0, 65535),
          read_only=True),
    Param('discovery_period', DISCOVERY_PERIOD, 'how often the topic list is read again',
          's (wall clock)', positive=True, read_only=True),
    Param('view_rate', VIEW_RATE, 'most robot poses per second of sim time', positive=True,
          read_only=True),
))


class FoxgloveBridge(Node):
    """The graph's topics and the robot's pose, served to Foxglove."""

    def __init__(self):
        super().__init__('foxglove_bridge')
        p = NodeParameters(self, PARAMS).values     # ValueError: a refused value -> exit 2
        address, port, view_rate = p['address'], p['port'], p['view_rate']
        self.discovery_period = p['discovery_period']
        self.view_period_ns = int(1e9 / view_rate)
        self.robot = declare_robot_params(self)

        self.fox = foxglove.Context()
        try:
            self.server = foxglove.start_server(name='balancebot', host=address, port=port,
                                                context=self.fox)
        except Exception as exc:  # the SDK raises RuntimeError for a port in use
            raise ValueError(f'cannot serve Foxglove on {address}:{port}: {exc}') from None
        self.port = self.server.port
        self.get_logger().info(f'Foxglove WebSocket server on ws://{address}:{self.port}')

        self._channels: dict[str, foxglove.Channel] = {}
        self._bridged: dict[str, object] = {}
        self._skipped: set[str] = set()
        self.tf_channel = FrameTransformsChannel(TF_TOPIC, context=self.fox)
        self.scene_channel = SceneUpdateChannel(SCENE_TOPIC, context=self.fox)
        self.urdf_channel = foxglove.Channel(ROBOT_DESCRIPTION, message_encoding='cdr',
                                             schema=ros2msg_schema('std_msgs/msg/String'),
                                             context=self.fox)
        self.travel_channel, self.accel_channel, self.controller_channel = (
            foxglove.Channel(topic, schema=JSON_SCHEMAS[topic], context=self.fox)
            for topic in (TRAVEL_TOPIC, ACCEL_TOPIC, CONTROLLER_TOPIC))
        urdf = String()
        urdf.data = robot_urdf(self.robot)
        self._urdf_cdr = serialize_message(urdf)

        self.true_tilt = 0.0
        self.tilt = 0.0
        self.encoder_travel: float | None = None
        self._last_view_ns: int | None = None
        data = qos_profile_sensor_data
        self.create_subscription(Float64, '/sim/tilt', self._on_true_tilt, data)
        self.create_subscription(Float64, '/tilt', self._on_tilt, data)
        self.create_subscription(JointState, '/sim/joint_states', self._on_true_joints, data)
        self.create_subscription(JointState, '/joint_states', self._on_joints, data)
        self.create_subscription(Imu, '/imu/data_raw', self._on_imu, data)
        self.create_subscription(String, '/balance_controller/status', self._on_status, 10)

        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.discovery_period, self.discover, clock=wall)
        self.create_timer(STATIC_PERIOD, self._publish_static, clock=wall)
        self.discover()
        self._publish_static()

    # -- every topic -----------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def discover(self) -> None:
        """Bridge every topic not bridged yet (one type per topic; others are skipped once)."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._bridged or topic in self._skipped:
                continue
            if len(types) != 1:
                self._skip(topic, f'has {len(types)} types {types}')
                continue
            try:
                schema = ros2msg_schema(types[0])
                msg_class = import_message(types[0])
            except (FileNotFoundError, ImportError, AttributeError, ValueError) as exc:
                self._skip(topic, f'type {types[0]}: {exc}')
                continue
            channel = foxglove.Channel(topic, message_encoding='cdr', schema=schema,
                                       context=self.fox)
            self._channels[topic] = channel
            self._bridged[topic] = self.create_subscription(
                msg_class, topic, lambda data, ch=channel: ch.log(data, log_time=self._now_ns()),
                BRIDGE_QOS, raw=True)

    def _skip(self, topic: str, why: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warning(f'not bridging {topic}: {why}')

    # -- what the layout draws -------------------------------------------------------------
    def _publish_static(self) -> None:
        ns = self._now_ns()
        self.scene_channel.log(scene_update(self.robot, ns), log_time=ns)
        self.urdf_channel.log(self._urdf_cdr, log_time=ns)

    def _on_true_tilt(self, msg: Float64) -> None:
        self.true_tilt = msg.data

    def _on_tilt(self, msg: Float64) -> None:
        self.tilt = msg.data

    def _on_true_joints(self, msg: JointState) -> None:
        try:
            left, right = live_view.wheel_angles(msg.name, msg.position)
        except ValueError:
            return
        ns = self._now_ns()
        if self._last_view_ns is not None and 0 <= ns - self._last_view_ns < self.view_period_ns:
            return
        self._last_view_ns = ns
        theta = self.true_tilt
        self.tf_channel.log(frame_transforms(
            live_view.robot_transforms(self.robot, theta, left, right), ns), log_time=ns)
        self.travel_channel.log({
            'truth': live_view.wheel_travel(self.robot, 0.5 * (left + right), theta),
            'encoders': self.encoder_travel}, log_time=ns)

    def _on_joints(self, msg: JointState) -> None:
        try:
            left, right = live_view.wheel_angles(msg.name, msg.position)
        except ValueError:
            return
        self.encoder_travel = live_view.wheel_travel(self.robot, 0.5 * (left + right), self.tilt)

    def _on_imu(self, msg: Imu) -> None:
        a = msg.linear_acceleration
        self.accel_channel.log({'tilt': accel_pitch(a.x, a.z)}, log_time=self._now_ns())

    def _on_status(self, msg: String) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(status, dict):
            self.controller_channel.log(status, log_time=self._now_ns())

    def destroy_node(self):
        self.server.stop()
        return super().destroy_node()


def main(args=None):
    """``ros2 run bb_bringup foxglove_bridge [--ros-args -p port:=N -p address:=ADDR]``."""
    return run_node(FoxgloveBridge, args)


if __name__ == '__main__':
    raise SystemExit(main())
