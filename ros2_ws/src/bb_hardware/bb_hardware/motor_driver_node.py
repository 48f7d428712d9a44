"""Node ``motor_driver``: ``/wheel_pwm`` to two H-bridge channels through gpiozero.

A thin shell around :func:`bb_hardware.hbridge.channel_output` and
:class:`bb_hardware.gpio.MotorPins`: each valid ``[left, right]`` command sets, per channel,
the two direction pins and the PWM enable (``left_pins`` / ``right_pins`` = [dir_a, dir_b,
pwm], BCM numbers; ``pwm_frequency``; the report sketch's optional ``dead_zone_offset``;
``*_invert`` for a motor wired the other way). A command that is not two finite duties in
[-1, 1] is refused and counted (bb_common.wheel_command, the sim's rule) and the last valid
one kept; with no valid command for ``command_timeout`` s (node clock: sim time with the
simulator) the motors go to zero, as they do when the node stops (shutdown, SIGINT, SIGTERM).

``device: emulated``: the pins are gpiozero mock pins; after every change the node reads the
pins back and publishes the duty they drive on ``emulated_topic`` (the simulator listens there
instead of on /wheel_pwm: docs/hardware.md).
"""

from __future__ import annotations

import json
import sys
from functools import partial

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

from bb_common.node_params import NodeParameters
from bb_common.parameters import Param as _Param
from bb_common.parameters import ParamTable
from bb_common.throttled_log import ThrottledLogger
from bb_common.wheel_command import wheel_command_error
from bb_hardware.gpio import MotorPins, make_factory
from bb_hardware.hbridge import OFF, channel_output, output_duty
from bb_hardware.runtime import run_hardware_node

DEVICES = ('gpio', 'emulated')
EMULATED_TOPIC = '/emulated/wheel_pwm'
#: BCM pins (dir_a, dir_b, pwm): PWM on GPIO 12 / 13, the Pi's hardware-PWM capable pins
LEFT_PINS = [17, 27, 12]
RIGHT_PINS = [23, 24, 13]
PWM_FREQUENCY = 1000.0


# Every parameter of a driver is read at start only.
Param = partial(_Param, read_only=True)

#: The motor driver's parameters (config/hardware.yaml holds the same defaults, but for the ones
#: marked yaml=False; a test checks).
PARAMS = ParamTable((
    Param('device', 'gpio', 'gpio (gpiozero pins) or emulated (mock pins bridged to the '
          'simulator)', choices=DEVICES),
    Param('pin_factory', '', 'gpiozero pin factory: "" (its default), lgpio, mock', yaml=False),
    Param('left_pins', LEFT_PINS, 'left channel [dir_a, dir_b, pwm], BCM', length=3),
    Param('right_pins', RIGHT_PINS, 'right channel [dir_a, dir_b, pwm], BCM', length=3),
    Param('left_invert', False, 'swap the left direction pins'),
    Param('right_invert', False, 'swap the right direction pins'),
    Param('pwm_frequency', PWM_FREQUENCY, 'PWM frequency of the enable pins', 'Hz',
          range=(1.0, 100000.0)),
    Param('dead_zone_offset', 0.0, 'duty added to every non-zero command (the report sketch\'s '
          'offset)', range=(0.0, 0.5)),
    Param('command_timeout', 0.1, 'motors to zero after this long without a valid command',
          's (node clock)', range=(0.005, 10.0)),
    Param('emulated_topic', EMULATED_TOPIC, 'emulated: where the pins\' duty goes', yaml=False),
))


class MotorDriverNode(Node):
    """The ``motor_driver`` node (see module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('motor_driver', **kwargs)
        self._throttled = ThrottledLogger(self.get_logger())
        self.fatal = None
        self.channels = []
        p = NodeParameters(self, PARAMS).values     # ValueError: a refused value -> exit 2
        self.emulated = p['device'] == 'emulated'
        factory = make_factory('mock' if self.emulated else p['pin_factory'])
        self.offset = p['dead_zone_offset']
        self.invert = (p['left_invert'], p['right_invert'])
        self.timeout_ns = int(p['command_timeout'] * 1e9)
        for side in ('left', 'right'):   # DeviceError -> exit 3 naming the pin
            self.channels.append(MotorPins(side, p[f'{side}_pins'], p['pwm_frequency'],
                                           factory))
        self.counters = dict(commands=0, refused_commands=0, command_timeouts=0)
        self._last_command_ns = None
        self._timed_out = True
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.emulated_pub = (self.create_publisher(Float64MultiArray, p['emulated_topic'], qos)
                             if self.emulated else None)
        self.status_pub = self.create_publisher(String, '/motor_driver/status', 10)
        self.create_subscription(Float64MultiArray, '/wheel_pwm', self._on_command, qos)
        self.create_timer(min(0.02, p['command_timeout'] / 2.0), self._check_timeout)
        self.create_timer(1.0, self._publish_status)
        self.get_logger().info(
            f'H-bridge: left pins {list(p["left_pins"])}, right pins {list(p["right_pins"])} '
            f'(dir_a, dir_b, pwm), {p["pwm_frequency"]:g} Hz, offset {self.offset:g}, '
            f'{"emulated (mock pins)" if self.emulated else "GPIO"}')

    def _apply(self, duties) -> None:
        outputs = [channel_output(d, self.offset, inv) for d, inv in zip(duties, self.invert)]
        for ch, out in zip(self.channels, outputs):
            ch.set(out)
        if self.emulated_pub is not None:
            msg = Float64MultiArray()
            msg.data = [output_duty(ch.read(), inv) for ch, inv in zip(self.channels,
                                                                       self.invert)]
            self.emulated_pub.publish(msg)
            for ch in self.channels:
                ch.forget_history()

    def _on_command(self, msg: Float64MultiArray) -> None:
        reason = wheel_command_error(msg.data)
        if reason:
            self.counters['refused_commands'] += 1
            self._throttled.warning(
                f'/wheel_pwm refused ({reason}); {self.counters["refused_commands"]} refused so '
                f'far, keeping the last valid command', 1.0)
            return
        self.counters['commands'] += 1
        self._last_command_ns = self.get_clock().now().nanoseconds
        self._timed_out = False
        self._apply(msg.data)

    def _check_timeout(self) -> None:
        if self._timed_out or self._last_command_ns is None:
            return
        if self.get_clock().now().nanoseconds - self._last_command_ns > self.timeout_ns:
            self._timed_out = True
            self.counters['command_timeouts'] += 1
            self._apply((0.0, 0.0))
            self._throttled.warning('no valid /wheel_pwm within command_timeout: motors off', 1.0)

    def pin_outputs(self):
        return [ch.read() for ch in self.channels]

    def _publish_status(self) -> None:
        msg = String()
        msg.data = json.dumps(dict(self.counters, pins=[vars(o) for o in self.pin_outputs()]))
        self.status_pub.publish(msg)

    def destroy_node(self):
        """Motors to zero first, whatever else happens (shutdown, SIGINT, SIGTERM)."""
        try:
            if len(self.channels) == 2:
                self._apply((0.0, 0.0))
                self.get_logger().info(
                    f'node stopping: motors off, pins (dir_a, dir_b, pwm) now '
                    f'{[(o.dir_a, o.dir_b, o.pwm) for o in self.pin_outputs()]}')
        finally:
            for ch in self.channels:
                ch.set(OFF)
                ch.close()
            super().destroy_node()


def main(args=None):
    sys.exit(run_hardware_node(MotorDriverNode, args))


if __name__ == '__main__':
    main()
