"""Node ``encoders`` on the robot: quadrature encoders on GPIO publishing ``/joint_states``.

A thin shell around :class:`bb_hardware.quadrature.QuadratureDecoder` (one per wheel, fed by
gpiozero edge callbacks on the A and B pins) and bb_imu's :class:`~bb_imu.encoder.WindowedSpeed`
(the simulated encoders' eq. 41 speed). At ``sensor_rate`` it publishes, exactly as the simulated
``encoders`` node does (bb_imu.messages.joint_state_message), the joint names, the counted angle
``count * 2 pi / counts_per_rev`` [rad] and the windowed speed [rad/s], stamped with the
node's clock. ``decoding`` x1 (default, 562 counts per wheel revolution on the report's
motors), x4 (full quadrature, 2248) or report (the report's rising-edge-of-A interrupt, 562);
transitions with both channels changed are counted as illegal.

``device: emulated``: mock pins, driven from the simulator's ``/sim/joint_states``: for each
sample the wheel's motion since the last one becomes A/B edges on the mock pins (through the
same callbacks), and the node publishes once per sample with the sample's stamp.
"""

from __future__ import annotations

import json
import math
import sys
import threading
from functools import partial

from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from bb_common.node_params import NodeParameters
from bb_common.parameters import Param as _Param
from bb_common.parameters import ParamTable
from bb_common.stamps import stamp_ns
from bb_description.urdf import WHEEL_JOINTS
from bb_hardware.gpio import PULLS, EncoderPins, make_factory
from bb_hardware.quadrature import (DECODINGS, QuadratureDecoder, counts_per_cycle, edges,
                                    quarter, state_at)
from bb_hardware.runtime import run_hardware_node
from bb_imu.encoder import DEFAULT_COUNTS_PER_REV, DEFAULT_SPEED_WINDOW, WindowedSpeed
from bb_imu.messages import joint_state_message

DEVICES = ('gpio', 'emulated')
LEFT_PINS = [5, 6]      # BCM (A, B)
RIGHT_PINS = [16, 26]


# Every parameter of a driver is read at start only.
Param = partial(_Param, read_only=True)

#: The encoder driver's parameters (config/hardware.yaml holds the same defaults, but for the
#: ones marked yaml=False; a test checks).
PARAMS = ParamTable((
    Param('device', 'gpio', 'gpio or emulated (mock pins driven by /sim/joint_states)',
          choices=DEVICES),
    Param('pin_factory', '', 'gpiozero pin factory: "" (its default), lgpio, mock', yaml=False),
    Param('left_pins', LEFT_PINS, 'left encoder [A, B], BCM', length=2),
    Param('right_pins', RIGHT_PINS, 'right encoder [A, B], BCM', length=2),
    Param('left_invert', False, 'left encoder counts backward when the wheel rolls forward '
          '(mirrored motor)'),
    Param('right_invert', False, 'the same for the right encoder'),
    Param('encoder_pull', 'up', 'input pull resistors', choices=PULLS),
    Param('decoding', 'x1', 'quadrature decoding', choices=DECODINGS),
    Param('counts_per_rev', DEFAULT_COUNTS_PER_REV, 'counts per wheel revolution with this '
          'decoding (x4: 2248)', range=(1, 1_000_000)),
    Param('speed_window', DEFAULT_SPEED_WINDOW, 'speed from the count difference over this many '
          'samples', range=(1, 1000)),
    Param('sensor_rate', 200.0, 'publish rate (gpio)', 'Hz', positive=True),
    Param('joint_names', list(WHEEL_JOINTS), '[left, right] joint names', length=2, yaml=False),
    Param('frame_id', '', 'frame_id of /joint_states (the simulated encoders\' is "")',
          yaml=False),
))


class EncoderGpioNode(Node):
    """The ``encoders`` node on hardware (see module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('encoders', **kwargs)
        self.fatal = None
        self.pins = []
        p = NodeParameters(self, PARAMS).values     # ValueError: a refused value -> exit 2
        self.names = list(p['joint_names'])
        self.frame_id = p['frame_id']
        self.counts_per_rev = p['counts_per_rev']
        self.tick = 2.0 * math.pi / self.counts_per_rev
        self.cycles_per_rev = self.counts_per_rev / counts_per_cycle(p['decoding'])
        self.sign = (-1 if p['left_invert'] else 1, -1 if p['right_invert'] else 1)
        self.speed = WindowedSpeed(p['speed_window'], self.tick)
        self.emulated = p['device'] == 'emulated'
        factory = make_factory('mock' if self.emulated else p['pin_factory'])
        self._lock = threading.Lock()
        self.decoders = [QuadratureDecoder(p['decoding']) for _ in range(2)]
        for i, side in enumerate(('left', 'right')):
            self.pins.append(EncoderPins(side, p[f'{side}_pins'], self._edge_handler(i),
                                         pull=p['encoder_pull'], factory=factory))
        for dec, pins in zip(self.decoders, self.pins):
            dec.reset(pins.state())
        self.published = 0
        self._t0_ns = None
        self._last_ns = None
        self._quarters = None
        self.pub = self.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
        self.status_pub = self.create_publisher(String, '/encoders/status', 10)
        self.create_timer(1.0, self._publish_status)
        if self.emulated:
            self.create_subscription(JointState, '/sim/joint_states', self._on_sim_joints,
                                     qos_profile_sensor_data)
        else:
            self.create_timer(1.0 / p['sensor_rate'], self._on_timer)
        self.get_logger().info(
            f'encoders: left pins {list(p["left_pins"])}, right pins {list(p["right_pins"])} '
            f'(A, B), decoding {p["decoding"]}, {self.counts_per_rev} counts/rev, speed over '
            f'{p["speed_window"]} samples{", emulated (mock pins)" if self.emulated else ""}')

    def _edge_handler(self, wheel: int):
        def on_edge(channel: str, level: int) -> None:
            with self._lock:
                self.decoders[wheel].edge(channel, level)
        return on_edge

    # -- publishing ---------------------------------------------------------------------------
    def _publish(self, stamp, t_ns: int) -> None:
        with self._lock:
            counts = [s * d.count for s, d in zip(self.sign, self.decoders)]
        if self._t0_ns is None:
            self._t0_ns = t_ns
        velocity = self.speed.update((t_ns - self._t0_ns) * 1e-9, counts)
        self.pub.publish(joint_state_message(stamp, self.frame_id, self.names,
                                             [c * self.tick for c in counts], velocity))
        self.published += 1

    def _on_timer(self) -> None:
        now = self.get_clock().now()
        self._publish(now.to_msg(), now.nanoseconds)

    def _on_sim_joints(self, msg: JointState) -> None:
        """Emulation: the sim's wheel motion since the last sample as edges on the mock pins."""
        try:
            angles = [msg.position[list(msg.name).index(n)] for n in self.names]
        except (ValueError, IndexError):
            return
        if not all(math.isfinite(a) for a in angles):
            return
        t = stamp_ns(msg.header.stamp)
        # the encoder sees the wheel (mirrored when inverted); quarter cycles of A/B
        q = [quarter(s * a, self.cycles_per_rev) for s, a in zip(self.sign, angles)]
        if self._last_ns is not None and t == self._last_ns:
            return
        if self._last_ns is None or t < self._last_ns:
            self._start_emulation(angles, q)     # first sample, or a sim reset
        else:
            for pins, q0, q1 in zip(self.pins, self._quarters, q):
                for channel, level in edges(q0, q1):
                    pins.drive(channel, level)
                pins.forget_history()
        self._quarters = q
        self._last_ns = t
        self._publish(msg.header.stamp, t)

    def _start_emulation(self, angles, q) -> None:
        """Pins to the wheel's position, counters at the joint's angle (the simulated
        encoders' zero is the joint's zero), speed window restarted.

        The pins are driven before the lock is taken: a level that changes is an edge, and
        the mock pins call the edge handler, which takes the lock, at once in this thread
        (with the lock held here, the node hung for good). The counters are set after."""
        for pins, qi in zip(self.pins, q):
            level = state_at(qi)
            pins.drive('a', level[0])
            pins.drive('b', level[1])
            pins.forget_history()
        with self._lock:
            for pins, dec, s, a in zip(self.pins, self.decoders, self.sign, angles):
                dec.reset(pins.state())
                dec.count = s * math.floor(a / self.tick)
        self.speed.reset()
        self._t0_ns = None

    def _publish_status(self) -> None:
        msg = String()
        msg.data = json.dumps({'published': self.published,
                               'counts': [d.count for d in self.decoders],
                               'illegal_transitions': [d.illegal for d in self.decoders],
                               'edges': [d.edges for d in self.decoders]})
        self.status_pub.publish(msg)

    def destroy_node(self):
        for pins in self.pins:
            pins.close()
        super().destroy_node()


def main(args=None):
    sys.exit(run_hardware_node(EncoderGpioNode, args))


if __name__ == '__main__':
    main()
