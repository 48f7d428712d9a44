"""A trivial node for the ros2 command's tests (run as a separate process).

    python bb_cli_fixture_node.py talker TOPIC TYPE 'YAML' RATE_HZ [best_effort|reliable]
    python bb_cli_fixture_node.py params

``talker`` publishes the same message (fields from YAML) at RATE_HZ from an rclpy timer.
Both take ``--ros-args`` after their own arguments (e.g. ``-r __node:=other_name``).
``params`` is node ``bb_cli_param_node`` with parameters ``mode`` (string, 'lqr' or 'pid'; any
other value is refused with a reason), ``gain`` (double in [0, 10]) and ``limits.upper`` /
``limits.lower`` (doubles), and a service ``/bb_cli_reset`` (std_srvs/srv/Trigger) answering
``success: true, message: 'reset N'`` for its N-th call.
"""

import sys

import rclpy
import yaml
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from bb_ros2cli.msgconv import get_message, set_message_fields

MODES = ('lqr', 'pid')


class Talker(Node):
    def __init__(self, topic, type_name, values, rate, reliability):
        super().__init__('bb_cli_talker')
        msg_class = get_message(type_name)
        self.msg = msg_class()
        set_message_fields(self.msg, yaml.safe_load(values) or {})
        qos = QoSProfile(depth=5, reliability=(
            ReliabilityPolicy.BEST_EFFORT if reliability == 'best_effort'
            else ReliabilityPolicy.RELIABLE))
        self.pub = self.create_publisher(msg_class, topic, qos)
        self.timer = self.create_timer(1.0 / rate, lambda: self.pub.publish(self.msg))


class ParamNode(Node):
    def __init__(self):
        super().__init__('bb_cli_param_node')
        self.declare_parameter('mode', 'lqr', ParameterDescriptor(
            description='controller in charge: lqr or pid'))
        self.declare_parameter('gain', 0.785, ParameterDescriptor(
            description='a gain', floating_point_range=[
                FloatingPointRange(from_value=0.0, to_value=10.0, step=0.0)]))
        self.declare_parameter('limits.upper', 1.0)
        self.declare_parameter('limits.lower', -1.0)
        self.add_on_set_parameters_callback(self._check)
        from std_srvs.srv import Trigger
        self.resets = 0
        self.create_service(Trigger, '/bb_cli_reset', self._reset)

    def _reset(self, request, response):
        self.resets += 1
        response.success = True
        response.message = f'reset {self.resets}'
        return response

    def _check(self, params):
        for p in params:
            if p.name == 'mode' and p.value not in MODES:
                return SetParametersResult(
                    successful=False, reason=f"mode must be one of {', '.join(MODES)}, got '{p.value}'")
        return SetParametersResult(successful=True)


def main(argv):
    rclpy.init(args=argv)
    argv = rclpy.utilities.remove_ros_args(argv)
    if argv[1] == 'talker':
        reliability = argv[6] if len(argv) > 6 else 'reliable'
        node = Talker(argv[2], argv[3], argv[4], float(argv[5]), reliability)
    else:
        node = ParamNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
