"""Fixtures of bb_kalman's node tests: a probe that plays the IMU and records the outputs.

The DDS fixtures (``ros_env``, ``test_node``, ...) come from ``bb_common.pytest_plugin``
(this package's pytest.ini); this file adds ``imu_probe``.
"""

from __future__ import annotations

import math
import time

import pytest
from bb_common import testing as bbt
from bb_common.quaternion import has_orientation
from bb_common.stamps import stamp_ns, to_stamp
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

G = 9.81
PERIOD_NS = 5_000_000     # 200 Hz
PROBE_DEPTH = 200         # the probe's reader queues: 1 s of output at 200 Hz


class ImuProbe:
    """Publishes raw IMU samples to an estimator node and records what it publishes."""

    PERIOD_NS = PERIOD_NS

    def __init__(self, node, executor, proc, raw='/imu/data_raw', tilt='/tilt', imu='/imu/data',
                 bias='/tilt_estimator/gyro_bias', status_name='/tilt_estimator'):
        self.node, self.executor, self.proc = node, executor, proc
        self.topics = {'raw': raw, 'tilt': tilt, 'imu': imu, 'bias': bias}
        self.status_name = status_name
        self.pub = node.create_publisher(Imu, raw, qos_profile_sensor_data)
        self.imu = {}        # stamp [ns] -> sensor_msgs/Imu received with an estimate
        self.no_estimate = {}  # stamp [ns] -> sensor_msgs/Imu marked "no estimate" (REP-145)
        self.tilt = []       # /tilt values in arrival order
        self.bias = []       # gyro_bias values
        self.diag = []       # key/value dicts of our node's diagnostic status
        self.sent = []
        # the sensor-data QoS with a deep queue: a test process held up on a loaded machine
        # must not lose the estimator's messages in its own reader (depth 5 would)
        deep = QoSProfile(depth=PROBE_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(Imu, imu, self._on_imu, deep)
        node.create_subscription(Float64, tilt, lambda m: self.tilt.append(m.data), deep)
        node.create_subscription(Float64, bias, lambda m: self.bias.append(m.data),
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_imu(self, msg):
        out = self.imu if has_orientation(msg) else self.no_estimate
        out[stamp_ns(msg.header.stamp)] = msg

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name == self.status_name:
                self.diag.append({kv.key: kv.value for kv in s.values})

    def wait_connected(self, timeout=15.0):
        n = self.node
        bbt.wait_for(
            lambda: (self.pub.get_subscription_count() >= 1
                     and n.count_publishers(self.topics['imu']) >= 1
                     and n.count_publishers(self.topics['tilt']) >= 1
                     and n.count_publishers(self.topics['bias']) >= 1),
            timeout, self.executor, processes=[self.proc],
            describe=lambda: f'estimator not connected; output:\n{self.proc.output()[-2000:]}')

    def spin_for(self, seconds):
        """Pace the publications (spinning meanwhile): not a wait for a condition."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=left)

    def send(self, t_ns, gyro=(0.0, 0.0, 0.0), tilt=0.0, accel_extra=(0.0, 0.0, 0.0)):
        m = Imu()
        to_stamp(t_ns, m.header.stamp)
        m.header.frame_id = 'imu_link'
        m.orientation_covariance[0] = -1.0
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = gyro
        m.linear_acceleration.x = -G * math.sin(tilt) + accel_extra[0]
        m.linear_acceleration.y = accel_extra[1]
        m.linear_acceleration.z = G * math.cos(tilt) + accel_extra[2]
        m.angular_velocity_covariance[0] = m.angular_velocity_covariance[4] = \
            m.angular_velocity_covariance[8] = 1e-6
        m.linear_acceleration_covariance[0] = m.linear_acceleration_covariance[4] = \
            m.linear_acceleration_covariance[8] = 1e-3
        self.pub.publish(m)
        self.sent.append(int(t_ns))

    def next_stamp(self):
        return self.sent[-1] + PERIOD_NS

    def wait_output(self, t_ns, timeout=5.0):
        bbt.wait_for(lambda: t_ns in self.imu, timeout, self.executor, processes=[self.proc],
                     describe=lambda: f'no /imu/data for stamp {t_ns * 1e-9:.3f} s; '
                                      f'output:\n{self.proc.output()[-1500:]}')

    def start_up(self, t0, n_init, tilt, bias, extra=400):
        """Send stationary samples from ``t0`` [s] until the first estimate comes back.

        Returns ``(k, stamp)``: index of the first sample (of this batch) that got an estimate.
        """
        batch = []
        for k in range(n_init + extra):
            t = int(round(t0 * 1e9)) + k * PERIOD_NS
            self.send(t, gyro=bias, tilt=tilt)
            batch.append(t)
            self.spin_for(0.01)
            got = [i for i, s in enumerate(batch) if s in self.imu]
            if got:
                return got[0], batch[got[0]]
        raise AssertionError(f'no estimate after {len(batch)} samples; '
                             f'output:\n{self.proc.output()[-1500:]}')

    def tilt_of(self, t_ns):
        """Tilt of the estimate for stamp ``t_ns`` from its quaternion (must be on /tilt too)."""
        q = self.imu[t_ns].orientation
        theta = 2.0 * math.atan2(q.y, q.w)
        bbt.wait_for(lambda: any(abs(v - theta) < 1e-12 for v in self.tilt), 5.0, self.executor,
                     describe=lambda: f'/tilt never carried {theta}: {self.tilt[-5:]}')
        return theta

    def wait_diag(self, predicate, timeout=5.0):
        bbt.wait_for(lambda: any(predicate(d) for d in self.diag), timeout, self.executor,
                     processes=[self.proc],
                     describe=lambda: f'diagnostics: {self.diag[-1:] or "none"}')
        return next(d for d in reversed(self.diag) if predicate(d))


@pytest.fixture
def imu_probe():
    """The :class:`ImuProbe` class: ``imu_probe(node, executor, proc, tilt='/tilt', ...)``."""
    return ImuProbe
